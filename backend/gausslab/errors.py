"""Domain errors and the one JSON error shape of the API: ``{"detail": str, "errors"?: [...]}``."""

import math
from typing import Any

from fastapi import FastAPI, Request, status
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel


class ErrorBody(BaseModel):
    """The body of every error response."""

    detail: str
    errors: list[dict[str, Any]] | None = None


class NotFound(LookupError):
    """A record named in the path does not exist (404)."""


class Conflict(ValueError):
    """The request contradicts stored state (409)."""


class Invalid(ValueError):
    """The request is well-formed but cannot be carried out as asked (422)."""


class TooLarge(ValueError):
    """An uploaded document is larger than may be stored (413)."""


def _json_safe(value: Any) -> Any:
    """Echoed input may hold NaN or ±inf, which JSON cannot carry: say them as text."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


#: Fields whose values a validation error never echoes (``input`` of ``errors``).
SECRET_FIELDS = frozenset({"password", "secret"})
REDACTED = "<redacted>"


def _redact(error: dict[str, Any]) -> dict[str, Any]:
    """The error without any secret it echoes: the input of a secret field, or a secret
    field inside an echoed object (a missing field echoes the whole body)."""
    if "input" not in error:
        return error
    value = error["input"]
    if error.get("loc") and str(error["loc"][-1]) in SECRET_FIELDS:
        value = REDACTED
    elif isinstance(value, dict):
        value = {k: REDACTED if k in SECRET_FIELDS else v for k, v in value.items()}
    return error | {"input": value}


def _location(loc: tuple) -> str:
    return ".".join(str(part) for part in loc if part != "body") or "request"


def install_error_handlers(app: FastAPI) -> None:
    def handler(code: int):
        async def respond(_: Request, exc: Exception) -> JSONResponse:
            return JSONResponse({"detail": str(exc)}, status_code=code)

        return respond

    app.add_exception_handler(NotFound, handler(status.HTTP_404_NOT_FOUND))
    app.add_exception_handler(Conflict, handler(status.HTTP_409_CONFLICT))
    app.add_exception_handler(Invalid, handler(status.HTTP_422_UNPROCESSABLE_CONTENT))
    app.add_exception_handler(TooLarge, handler(status.HTTP_413_CONTENT_TOO_LARGE))

    @app.exception_handler(RequestValidationError)
    async def validation(_: Request, exc: RequestValidationError) -> JSONResponse:
        errors = _json_safe(jsonable_encoder([_redact(e) for e in exc.errors()],
                                             custom_encoder={Exception: str}))
        message = "; ".join(f"{_location(e['loc'])}: {e['msg']}" for e in errors)
        return JSONResponse(
            {"detail": message, "errors": errors},
            status_code=status.HTTP_422_UNPROCESSABLE_CONTENT,
        )


def document_errors(app: FastAPI) -> None:
    """Declare the one error shape in the OpenAPI schema (FastAPI's default 422 differs)."""
    build = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema:
            return app.openapi_schema
        schema = build()
        schemas = schema.setdefault("components", {}).setdefault("schemas", {})
        schemas.pop("HTTPValidationError", None)
        schemas.pop("ValidationError", None)
        schemas["ErrorBody"] = ErrorBody.model_json_schema()
        body = {"schema": {"$ref": "#/components/schemas/ErrorBody"}}
        error = {"content": {"application/json": body}}
        for path, operations in schema["paths"].items():
            for operation in operations.values():
                responses = operation.setdefault("responses", {})
                if "422" in responses or operation.get("requestBody"):
                    responses["422"] = {"description": "Invalid input", **error}
                if operation.get("security"):
                    responses.setdefault("401", {"description": "Not logged in", **error})
                    responses.setdefault("403", {"description": "Role not allowed", **error})
                if "{" in path:  # names a record that may not exist
                    responses.setdefault("404", {"description": "Not found", **error})
        app.openapi_schema = schema
        return schema

    app.openapi = openapi
