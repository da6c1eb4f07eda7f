"""The audit trail: every write records who, when and what changed.

A create stores the values given (:func:`record`); an update only the fields that
changed, each as ``{"field": {"before": …, "after": …}}``: take a :func:`snapshot` of
the record before changing it, change it, then call :func:`record_update`. Events are
never changed or deleted (database triggers refuse it); auditors read them filtered
(:func:`event_filters`), a page at a time or as CSV (:func:`events_csv`).
"""

import csv
import io
import json
from collections.abc import Iterator, Mapping, Sequence
from datetime import UTC, datetime
from typing import Any

from pydantic_core import to_jsonable_python
from sqlalchemy import ColumnElement, Select, func, inspect, select
from sqlalchemy.orm import Session, selectinload
from sqlalchemy.orm.exc import StaleDataError

from gausslab.audit.models import AuditEvent
from gausslab.auth.models import User
from gausslab.db import session_factory
from gausslab.errors import Conflict, Invalid
from gausslab.models import Base

#: The ``actor`` filter value that selects events done by no user (workers, imports).
SYSTEM_ACTOR = "system"
CSV_COLUMNS = ("id", "at", "actor_email", "action", "entity", "entity_id", "changes")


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


# --- updates: before and after -----------------------------------------------------------


def format_time(t: datetime) -> str:
    """ISO 8601 UTC with microseconds and Z, e.g. ``2026-12-13T10:00:00.250000Z``."""
    return t.astimezone(UTC).replace(tzinfo=None).isoformat(timespec="microseconds") + "Z"


def _json(value: Any) -> Any:
    """A value as the trail stores it: JSON types, times as :func:`format_time`."""
    if isinstance(value, datetime):
        return format_time(value)
    return to_jsonable_python(value)


def snapshot(entity: object, *fields: str) -> dict[str, Any]:
    """The column values of ``entity`` (only ``fields``, if given), as JSON values.

    Take it before changing the record and pass it to :func:`record_update`; the values
    are copies, so changing the record afterwards (even a JSON column in place) leaves
    the snapshot as it was.
    """
    names = fields or [attr.key for attr in inspect(entity).mapper.column_attrs]
    return {name: _json(getattr(entity, name)) for name in names}


def diff(before: Mapping[str, Any], after: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """The fields whose values differ, as ``{"field": {"before": …, "after": …}}``.

    Values are compared as JSON (a field missing on one side counts as None there).
    """
    old, new = ({name: _json(v) for name, v in values.items()} for values in (before, after))
    return {
        name: {"before": old.get(name), "after": new.get(name)}
        for name in dict.fromkeys([*old, *new])
        if old.get(name) != new.get(name)
    }


def record_update(
    session: Session,
    *,
    actor: User | None,
    entity: object,
    before: Mapping[str, Any],
    after: Mapping[str, Any] | None = None,
    action: str = "update",
) -> AuditEvent | None:
    """Append an update of ``entity`` that stores only the fields that changed.

    ``before``: the values before the change (:func:`snapshot`); ``after``: the values
    after it, by default the same fields read from ``entity`` now. Nothing is recorded,
    and None returned, when no field changed.
    """
    changes = diff(before, snapshot(entity, *before) if after is None else after)
    if not changes:
        return None
    return record(session, actor=actor, action=action, entity=entity, changes=changes)


# --- versioned records: an edit from a stale copy is refused, never merged ---------------
def changed_since(what: str, entity_id: int, version: int) -> Conflict:
    """The 409 of an edit made from ``version`` when the record has moved on."""
    return Conflict(f"version: {what} {entity_id} was changed by someone else since "
                    f"version {version}; reload it and apply your change again")


def check_version(entity: Any, version: int, what: str) -> None:
    if version != entity.version:
        raise changed_since(what, entity.id, version)


def apply_update(session: Session, entity: Any, changes: Mapping[str, Any], *, version: int,
                 what: str, actor: User | None) -> None:
    """Set ``changes`` on ``entity`` (a record with a ``version_id_col``) read at
    ``version``, audited with before and after. A stale version is a 409, checked here and
    again by the UPDATE itself (… WHERE version = the one read), so that a write racing
    ours between the read and the flush is refused as well."""
    check_version(entity, version, what)
    if not changes:
        return
    before = snapshot(entity, *changes)
    for name, value in changes.items():
        setattr(entity, name, value)
    record_update(session, actor=actor, entity=entity, before=before)
    try:
        session.flush()
    except StaleDataError:
        session.rollback()
        raise changed_since(what, entity.id, version) from None


# --- reading the trail -------------------------------------------------------------------


def _actor_condition(session: Session, actor: str) -> ColumnElement[bool]:
    if actor.strip().lower() == SYSTEM_ACTOR:
        return AuditEvent.actor_id.is_(None)
    if actor.strip().isdigit():
        user = session.get(User, int(actor))
    else:
        user = session.scalar(select(User).where(func.lower(User.email) == actor.strip().lower()))
    if user is None:
        raise Invalid(f"actor: no user has the email or id {actor!r} (give a user's email or "
                      f"id, or {SYSTEM_ACTOR!r} for events done by no user)")
    return AuditEvent.actor_id == user.id


def event_filters(
    session: Session,
    *,
    entity: str | None = None,
    entity_id: int | None = None,
    actor: str | None = None,
    action: str | None = None,
    start: datetime | None = None,
    end: datetime | None = None,
) -> list[ColumnElement[bool]]:
    """The conditions of an auditor's query: events of ``entity`` (a table name) and
    ``entity_id``, by ``actor`` (a user's email or id, or ``"system"``), of ``action``,
    at ``start`` ≤ time < ``end`` (UTC-aware).

    Raises :class:`~gausslab.errors.Invalid` (422) for an unknown table or user, a time
    without a UTC offset, or ``end`` before ``start``.
    """
    conditions: list[ColumnElement[bool]] = []
    if entity is not None:
        if entity not in Base.metadata.tables:
            raise Invalid(f"entity: {entity!r} is not a table; use one of "
                          + ", ".join(sorted(Base.metadata.tables)))
        conditions.append(AuditEvent.entity == entity)
    if entity_id is not None:
        conditions.append(AuditEvent.entity_id == entity_id)
    if actor is not None:
        conditions.append(_actor_condition(session, actor))
    if action is not None:
        conditions.append(AuditEvent.action == action)
    for name, t in (("from", start), ("to", end)):
        if t is not None and t.tzinfo is None:
            raise Invalid(f"{name}: {t.isoformat()} has no UTC offset; add Z for UTC "
                          f"(e.g. {t.isoformat()}Z)")
    if start is not None and end is not None and end < start:
        raise Invalid(f"to ({end.isoformat()}) is before from ({start.isoformat()})")
    if start is not None:
        conditions.append(AuditEvent.at >= start)
    if end is not None:
        conditions.append(AuditEvent.at < end)
    return conditions


def events_query(conditions: Sequence[ColumnElement[bool]] = ()) -> Select:
    """Events matching ``conditions`` (:func:`event_filters`), newest first."""
    return (select(AuditEvent).options(selectinload(AuditEvent.actor)).where(*conditions)
            .order_by(AuditEvent.id.desc()))


def events_csv(
    session: Session, conditions: Sequence[ColumnElement[bool]] = (), *, chunk_rows: int = 1000
) -> Iterator[str]:
    """Events matching ``conditions`` as CSV text chunks, oldest first: :data:`CSV_COLUMNS`,
    times ISO 8601 UTC with Z, ``changes`` as compact JSON, quoted by :mod:`csv`."""
    rows = session.execute(
        select(AuditEvent.id, AuditEvent.at, User.email, AuditEvent.action, AuditEvent.entity,
               AuditEvent.entity_id, AuditEvent.changes)
        .outerjoin(User, User.id == AuditEvent.actor_id)
        .where(*conditions).order_by(AuditEvent.id)
        .execution_options(yield_per=chunk_rows))
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for n, (event_id, at, email, action, entity, entity_id, changes) in enumerate(rows, 1):
        writer.writerow([event_id, format_time(at), email or "", action, entity, entity_id,
                         json.dumps(changes, separators=(",", ":"), ensure_ascii=False)])
        if n % chunk_rows == 0:
            yield buffer.getvalue()
            buffer.seek(0)
            buffer.truncate()
    if buffer.tell():
        yield buffer.getvalue()


def stream_events_csv(conditions: Sequence[ColumnElement[bool]] = ()) -> Iterator[str]:
    """:func:`events_csv` in a session of its own (for a streamed HTTP response)."""
    with session_factory()() as session:
        yield from events_csv(session, conditions)
