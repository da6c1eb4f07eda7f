"""The FastAPI application: REST under /api/v1, OpenAPI at /docs, the built frontend at /."""

from pathlib import Path

from fastapi import APIRouter, FastAPI
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles
from sqlalchemy import text

from gausslab import __version__
from gausslab.audit.router import router as audit_router
from gausslab.auth.router import router as auth_router
from gausslab.auth.router import users_router
from gausslab.budgets.router import router as budgets_router
from gausslab.calculate.router import router as calculate_router
from gausslab.certificates.router import public as verification_router
from gausslab.certificates.router import router as certificates_router
from gausslab.comparisons.router import router as comparisons_router
from gausslab.deps import SessionDep
from gausslab.errors import NotFound, document_errors, install_error_handlers
from gausslab.lab.router import router as lab_router
from gausslab.reviews.router import router as reviews_router
from gausslab.runs.live import MESSAGE_MODELS
from gausslab.runs.live import router as live_router
from gausslab.runs.router import router as runs_router
from gausslab.settings import get_settings

API_PREFIX = "/api/v1"


def _health_router() -> APIRouter:
    router = APIRouter(tags=["health"])

    @router.get("/health")
    def health(session: SessionDep) -> dict[str, str]:
        session.execute(text("SELECT 1"))
        return {"status": "ok", "database": "ok", "version": __version__}

    return router


def _serve_frontend(app: FastAPI, dist: Path) -> None:
    """Serve the built single-page app; unknown paths fall back to index.html."""
    index = dist / "index.html"
    if not index.is_file():
        return
    app.mount("/assets", StaticFiles(directory=dist / "assets"), name="assets")

    @app.get("/{path:path}", include_in_schema=False)
    def spa(path: str) -> FileResponse:
        if path.startswith("api/"):
            raise NotFound(f"no API endpoint /{path}")
        candidate = (dist / path).resolve()
        if path and candidate.is_file() and candidate.is_relative_to(dist.resolve()):
            return FileResponse(candidate)
        return FileResponse(index)


def document_models(app: FastAPI, models) -> None:
    """Add models that no JSON endpoint names (stream messages) to the OpenAPI schema."""
    build = app.openapi

    def openapi():
        if not app.openapi_schema:
            schema = build()
            schemas = schema.setdefault("components", {}).setdefault("schemas", {})
            for model in models:
                definition = model.model_json_schema(ref_template="#/components/schemas/{model}")
                schemas.update(definition.pop("$defs", {}))
                schemas[model.__name__] = definition
        return app.openapi_schema

    app.openapi = openapi


def create_app() -> FastAPI:
    settings = get_settings()
    app = FastAPI(
        title="Gausslab",
        version=__version__,
        description="Calibration of tri-axial coil systems and magnetometers.",
        docs_url="/docs",
        openapi_url=f"{API_PREFIX}/openapi.json",
    )
    install_error_handlers(app)
    document_errors(app)
    document_models(app, MESSAGE_MODELS)
    for router in [_health_router(), auth_router, users_router, lab_router, runs_router, reviews_router,
                   live_router, budgets_router, certificates_router, comparisons_router,
                   audit_router, calculate_router, verification_router]:
        app.include_router(router, prefix=API_PREFIX)
    _serve_frontend(app, settings.frontend_dist)
    return app


app = create_app()
