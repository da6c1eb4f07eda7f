"""The review of a solved run: who submitted, approved or returned it, and why."""

from datetime import datetime
from enum import StrEnum

from sqlalchemy import ForeignKey, String
from sqlalchemy.orm import Mapped, mapped_column, relationship

from gausslab.auth.models import User
from gausslab.db import Base, UTCDateTime, utcnow


class ReviewAction(StrEnum):
    submit = "submit"  # the technician asks for review: solved → submitted
    approve = "approve"  # a second person accepts it: submitted → approved
    return_ = "return"  # … or sends it back with comments: submitted → solved


class RunReview(Base):
    """One step of a run's review; history, never changed (the database refuses it)."""

    __tablename__ = "run_reviews"

    id: Mapped[int] = mapped_column(primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id"), index=True)
    action: Mapped[ReviewAction] = mapped_column(String(20))
    actor_id: Mapped[int] = mapped_column(ForeignKey("users.id"))
    comment: Mapped[str] = mapped_column(default="", server_default="")
    at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)

    actor: Mapped[User] = relationship()

    @property
    def actor_email(self) -> str:
        return self.actor.email
