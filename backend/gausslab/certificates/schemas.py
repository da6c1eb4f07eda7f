from datetime import datetime

from pydantic import BaseModel, ConfigDict


class CertificateRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    number: str
    result_id: int
    issued_at: datetime
    sha256: str
