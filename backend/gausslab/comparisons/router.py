from typing import Annotated

from fastapi import APIRouter, File, Query, UploadFile, status
from fastapi.responses import Response

from gausslab.comparisons import service
from gausslab.comparisons.report import render_report
from gausslab.comparisons.schemas import (
    ComparisonCreate,
    ComparisonDetail,
    ComparisonRead,
    EntryCreate,
    EntryRead,
)
from gausslab.db import utcnow
from gausslab.deps import CurrentUser, Operator, SessionDep
from gausslab.pagination import Page, Paging, paginate
from gausslab.settings import get_settings

router = APIRouter(prefix="/comparisons", tags=["comparisons"])


@router.get("")
def list_comparisons(session: SessionDep, _: CurrentUser, paging: Paging,
                     q: Annotated[str | None, Query(max_length=100)] = None
                     ) -> Page[ComparisonRead]:
    return paginate(session, service.comparisons_query(q), paging, ComparisonRead)


@router.post("", status_code=status.HTTP_201_CREATED)
def create_comparison(session: SessionDep, user: Operator, data: ComparisonCreate
                      ) -> ComparisonDetail:
    comparison = service.create_comparison(session, data, actor=user)
    return service.detail(comparison)


@router.get("/{comparison_id}")
def get_comparison(session: SessionDep, _: CurrentUser, comparison_id: int) -> ComparisonDetail:
    """The entries, and per measurand each entry's difference and E_n against the
    reference (uncertainties at k = 2)."""
    return service.detail(service.get_comparison(session, comparison_id))


@router.post("/{comparison_id}/entries", status_code=status.HTTP_201_CREATED)
def add_entry(session: SessionDep, user: Operator, comparison_id: int, data: EntryCreate
              ) -> EntryRead:
    comparison = service.get_comparison(session, comparison_id)
    return EntryRead.model_validate(service.add_entry(session, comparison, data, actor=user))


@router.post("/{comparison_id}/import", status_code=status.HTTP_201_CREATED)
def import_entries(session: SessionDep, user: Operator, comparison_id: int,
                   file: Annotated[UploadFile, File(
                       description="CSV with a header: measurand, laboratory, method, value, "
                       "expanded_uncertainty[, coverage_factor, is_reference, note]")]
                   ) -> ComparisonDetail:
    """Another laboratory's results from a CSV file; nothing is stored if a row is bad
    (422 naming the line)."""
    comparison = service.get_comparison(session, comparison_id)
    service.import_entries(session, comparison, file.file.read(),
                           filename=file.filename or "the file", actor=user)
    session.expire(comparison, ["entries"])
    return service.detail(comparison)


@router.get("/{comparison_id}/report.pdf", response_class=Response,
            responses={200: {"content": {"application/pdf": {}}}})
def download_report(session: SessionDep, _: CurrentUser, comparison_id: int) -> Response:
    detail = service.detail(service.get_comparison(session, comparison_id))
    pdf = render_report(detail, lab_name=get_settings().lab_name, generated_at=utcnow())
    return Response(pdf, media_type="application/pdf", headers={
        "Content-Disposition": f'attachment; filename="comparison-{comparison_id}.pdf"'})
