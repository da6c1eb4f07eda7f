from typing import Annotated

from fastapi import APIRouter, Query

from gausslab.audit import service
from gausslab.audit.schemas import AuditEventRead
from gausslab.deps import CurrentUser, SessionDep
from gausslab.pagination import Page, Paging, paginate

router = APIRouter(prefix="/audit", tags=["audit"])


@router.get("")
def list_events(
    session: SessionDep,
    _: CurrentUser,
    paging: Paging,
    entity: Annotated[str | None, Query(description="table name, e.g. runs")] = None,
    entity_id: int | None = None,
) -> Page[AuditEventRead]:
    return paginate(session, service.events_query(entity, entity_id), paging, AuditEventRead)
