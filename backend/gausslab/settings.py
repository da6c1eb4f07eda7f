"""Settings from the environment (prefix ``GAUSSLAB_``); one instance per process."""

from functools import lru_cache
from pathlib import Path

from pydantic import model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

# Demo/test only: anything else must set GAUSSLAB_SECRET_KEY.
INSECURE_DEFAULT_SECRET = "insecure-demo-secret-change-me-before-use"  # >= 32 bytes for HS256
REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_DATA_DIR = REPO_ROOT / "var"


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="GAUSSLAB_")

    mode: str = "production"  # production | demo | test
    database_url: str = "postgresql+psycopg://postgres@127.0.0.1:5432/gausslab"
    broker_url: str = "redis://127.0.0.1:6379/0"
    secret_key: str = INSECURE_DEFAULT_SECRET
    access_token_minutes: int = 12 * 60
    # Files of the embedded demo (SQLite database, broker folder, station descriptor).
    data_dir: Path = DEFAULT_DATA_DIR
    # JSON descriptor of the lab station (instruments, ports) the station worker drives;
    # default: station.json in data_dir.
    station_file: Path | None = None
    station_name: str = "sim"
    frontend_dist: Path = REPO_ROOT / "frontend" / "dist"
    lab_name: str = "Gausslab Magnetic Calibration Laboratory"
    lab_address: str = ""  # postal address lines separated by ";" (on every certificate)
    lab_country: str = "CZ"  # ISO 3166-1 alpha-2, the DCC's country code
    # PEM (PKCS#8) Ed25519 private key that signs issued certificates (`gausslab keygen`);
    # demo/test derive one from the secret key instead.
    signing_key_file: Path | None = None

    @model_validator(mode="after")
    def _defaults_and_secret(self) -> "Settings":
        if self.station_file is None:
            self.station_file = self.data_dir / "station.json"
        if self.mode == "production" and self.secret_key == INSECURE_DEFAULT_SECRET:
            raise ValueError(
                "GAUSSLAB_SECRET_KEY must be set outside demo/test mode "
                "(set GAUSSLAB_MODE=demo for the embedded demo)"
            )
        return self


@lru_cache
def get_settings() -> Settings:
    return Settings()
