"""The schema comes only from Alembic: migrations and models must agree."""

import json
import subprocess
import sys
from pathlib import Path

from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext

from gausslab.models import Base

ROOT = Path(__file__).resolve().parents[1]


def test_migrations_match_models(database):
    from gausslab.db import get_engine

    with get_engine().connect() as conn:
        diff = compare_metadata(MigrationContext.configure(conn), Base.metadata)
    assert diff == [], f"models and migrations differ: {diff}"


def test_migrations_run_on_sqlite(tmp_path):
    url = f"sqlite:///{tmp_path / 'fresh.sqlite'}"
    done = subprocess.run(
        [sys.executable, "-m", "gausslab.cli", "migrate"],
        env={"GAUSSLAB_MODE": "demo", "GAUSSLAB_DATABASE_URL": url, "PATH": ""},
        capture_output=True, text=True, check=False,
    )
    assert done.returncode == 0, done.stderr


def test_committed_openapi_matches_the_app():
    """The frontend's client is generated from frontend/openapi.json; it must be current."""
    from gausslab.app import create_app

    committed = json.loads((ROOT / "frontend" / "openapi.json").read_text())
    assert committed == json.loads(json.dumps(create_app().openapi())), (
        "frontend/openapi.json is stale: run `npm run gen:api` in frontend/"
    )
