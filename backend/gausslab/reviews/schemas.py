from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field

from gausslab.reviews.models import ReviewAction


class ReviewComment(BaseModel):
    comment: str = Field(default="", max_length=5000)


class ReturnComment(BaseModel):
    comment: str = Field(min_length=1, max_length=5000,
                         description="what the technician must look at: required")


class RunReviewRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    run_id: int
    action: ReviewAction
    actor_email: str
    comment: str
    at: datetime


class ApprovalRead(BaseModel):
    review: RunReviewRead
    parameter_set_version: int | None = Field(
        description="the coil system's new parameter version, for a coil-constant or "
        "orthogonality run")
