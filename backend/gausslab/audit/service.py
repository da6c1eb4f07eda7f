"""The audit trail: every write records who, when and what changed."""

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from gausslab.audit.models import AuditEvent
from gausslab.auth.models import User


def record(
    session: Session,
    *,
    actor: User | None,
    action: str,
    entity: object,
    changes: dict[str, Any] | None = None,
) -> AuditEvent:
    """Append an event for ``entity`` (a flushed ORM object) in the current transaction."""
    event = AuditEvent(
        actor_id=actor.id if actor else None,
        action=action,
        entity=entity.__tablename__,
        entity_id=entity.id,
        changes=changes or {},
    )
    session.add(event)
    return event


def events_query(entity: str | None = None, entity_id: int | None = None):
    query = select(AuditEvent).order_by(AuditEvent.id.desc())
    if entity is not None:
        query = query.where(AuditEvent.entity == entity)
    if entity_id is not None:
        query = query.where(AuditEvent.entity_id == entity_id)
    return query
