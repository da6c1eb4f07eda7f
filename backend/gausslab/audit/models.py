from datetime import datetime
from typing import Any

from sqlalchemy import JSON, ForeignKey, String
from sqlalchemy.orm import Mapped, mapped_column, relationship

from gausslab.auth.models import User
from gausslab.db import Base, UTCDateTime, utcnow


class AuditEvent(Base):
    """Who did what to which record, when. Append-only (a database trigger enforces it).

    ``changes`` of a create holds the values given; of an update, only the fields that
    changed, each as ``{"before": …, "after": …}`` (:func:`gausslab.audit.service.record_update`).
    """

    __tablename__ = "audit_events"

    id: Mapped[int] = mapped_column(primary_key=True)
    at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    actor_id: Mapped[int | None] = mapped_column(ForeignKey("users.id"))  # None: the system
    action: Mapped[str] = mapped_column(String(40))  # create, update, issue, state, ...
    entity: Mapped[str] = mapped_column(String(40))  # table name
    entity_id: Mapped[int]
    changes: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)

    actor: Mapped[User | None] = relationship(viewonly=True)

    @property
    def actor_email(self) -> str | None:
        return self.actor.email if self.actor else None
