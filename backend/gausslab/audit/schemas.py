from datetime import datetime
from typing import Any

from pydantic import BaseModel, ConfigDict, Field


class AuditEventRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    at: datetime
    actor_id: int | None = Field(description="None: done by the system (a worker, a seed)")
    actor_email: str | None
    action: str
    entity: str = Field(description="the table name, e.g. runs")
    entity_id: int
    changes: dict[str, Any] = Field(
        description='a create: the values given; an update: only the fields that changed, '
        'as {"field": {"before": …, "after": …}}')
