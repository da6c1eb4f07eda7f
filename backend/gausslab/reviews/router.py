from fastapi import APIRouter

from gausslab.deps import CurrentUser, Operator, Reviewer, SessionDep
from gausslab.pagination import Page, Paging, paginate
from gausslab.reviews import service
from gausslab.reviews.schemas import ApprovalRead, ReturnComment, ReviewComment, RunReviewRead
from gausslab.runs import service as runs

router = APIRouter(prefix="/runs/{run_id}", tags=["reviews"])


@router.get("/reviews")
def list_reviews(session: SessionDep, _: CurrentUser, run_id: int, paging: Paging
                 ) -> Page[RunReviewRead]:
    """The run's review history, oldest first."""
    runs.get_run(session, run_id)
    return paginate(session, service.reviews_query(run_id), paging, RunReviewRead)


@router.post("/submit")
def submit_run(session: SessionDep, user: Operator, run_id: int, data: ReviewComment
               ) -> RunReviewRead:
    """Ask for review of a solved run."""
    return RunReviewRead.model_validate(
        service.submit(session, run_id, actor=user, comment=data.comment))


@router.post("/approve")
def approve_run(session: SessionDep, user: Reviewer, run_id: int, data: ReviewComment
                ) -> ApprovalRead:
    """Approve a submitted run (not one's own: four eyes). A coil-constant or orthogonality
    result becomes the coil system's next parameter version."""
    review, parameter_set = service.approve(session, run_id, actor=user, comment=data.comment)
    return ApprovalRead(review=RunReviewRead.model_validate(review),
                        parameter_set_version=parameter_set.version if parameter_set else None)


@router.post("/return")
def return_run(session: SessionDep, user: Reviewer, run_id: int, data: ReturnComment
               ) -> RunReviewRead:
    """Send a submitted run back to the technician with comments (it is solved again)."""
    return RunReviewRead.model_validate(
        service.return_for_rework(session, run_id, actor=user, comment=data.comment))
