"""Domain errors and the one JSON error shape of the API: ``{"detail": str, "errors"?: [...]}``."""

from fastapi import FastAPI, Request, status
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse


class NotFound(LookupError):
    """A record named in the path does not exist (404)."""


class Conflict(ValueError):
    """The request contradicts stored state (409)."""


class Invalid(ValueError):
    """The request is well-formed but cannot be carried out as asked (422)."""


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

    @app.exception_handler(RequestValidationError)
    async def validation(_: Request, exc: RequestValidationError) -> JSONResponse:
        errors = jsonable_encoder(exc.errors(), custom_encoder={Exception: str})
        message = "; ".join(f"{_location(e['loc'])}: {e['msg']}" for e in errors)
        return JSONResponse(
            {"detail": message, "errors": errors},
            status_code=status.HTTP_422_UNPROCESSABLE_CONTENT,
        )
