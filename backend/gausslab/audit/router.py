"""The audit trail, read-only: there is no route that changes or deletes an event."""

from datetime import datetime
from typing import Annotated

from fastapi import APIRouter, Depends, Query
from fastapi.responses import StreamingResponse
from sqlalchemy import ColumnElement

from gausslab.audit import service
from gausslab.audit.schemas import AuditEventRead
from gausslab.deps import CurrentUser, SessionDep
from gausslab.pagination import Page, Paging, paginate

router = APIRouter(prefix="/audit", tags=["audit"])

_TIME = "UTC ISO 8601 with Z or an offset, e.g. 2026-12-13T10:00:00Z"


def audit_filters(
    session: SessionDep,
    entity: Annotated[str | None, Query(description="table name, e.g. runs")] = None,
    entity_id: int | None = None,
    actor: Annotated[str | None, Query(
        description=f"a user's email or id, or {service.SYSTEM_ACTOR!r} (done by no user)")]
    = None,
    action: Annotated[str | None, Query(max_length=40, description="e.g. create, update, state")]
    = None,
    start: Annotated[datetime | None, Query(alias="from", description=f"at or after; {_TIME}")]
    = None,
    end: Annotated[datetime | None, Query(alias="to", description=f"before; {_TIME}")] = None,
) -> list[ColumnElement[bool]]:
    """The filters shared by the list and the CSV export (a bad one is a 422)."""
    return service.event_filters(session, entity=entity, entity_id=entity_id, actor=actor,
                                 action=action, start=start, end=end)


AuditFilters = Annotated[list[ColumnElement[bool]], Depends(audit_filters)]


@router.get("")
def list_events(
    session: SessionDep, _: CurrentUser, filters: AuditFilters, paging: Paging
) -> Page[AuditEventRead]:
    """Audit events, newest first, filtered by the query parameters."""
    return paginate(session, service.events_query(filters), paging, AuditEventRead)


@router.get(
    ".csv",
    response_class=StreamingResponse,
    responses={200: {"content": {"text/csv": {}}, "description": "the matching events"}},
)
def export_events(_: CurrentUser, filters: AuditFilters) -> StreamingResponse:
    """The events matching the same filters as CSV, oldest first, streamed: id, at (UTC
    ISO 8601 with Z), actor_email (empty: the system), action, entity, entity_id, changes
    (compact JSON)."""
    return StreamingResponse(
        service.stream_events_csv(filters), media_type="text/csv; charset=utf-8",
        headers={"Content-Disposition": 'attachment; filename="audit.csv"'})
