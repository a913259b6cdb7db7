"""The FastAPI application: routers, error handlers, and `serve()` for `arboids serve`."""

from __future__ import annotations

from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI, Request, status
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import ValidationError

from .. import service
from .routes import evaluations, jobs, matrix, pool, ratings
from .settings import Settings, settings_from_env

_STATUS = ((service.NotFound, status.HTTP_404_NOT_FOUND),
           (service.Conflict, status.HTTP_409_CONFLICT),
           (service.LeagueError, status.HTTP_400_BAD_REQUEST))


def _summary(errors: list[dict]) -> str:
    """'body.config.phases.0.side: Input should be ...; ...' — one line naming each field."""
    return "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in errors)


def create_app(settings: Settings) -> FastAPI:
    @asynccontextmanager
    async def lifespan(_app: FastAPI):
        yield
        service.close_databases()

    app = FastAPI(title="ARBoids league", version="1", lifespan=lifespan,
                  description="Adversarial league of ARBoids defenders and attackers. GET "
                  "requests are open; every POST needs `Authorization: Bearer <token>`.")
    app.state.settings = settings

    @app.exception_handler(service.LeagueError)
    async def league_error(_request: Request, error: service.LeagueError) -> JSONResponse:
        code = next(code for kind, code in _STATUS if isinstance(error, kind))
        return JSONResponse({"detail": str(error)}, status_code=code)

    @app.exception_handler(RequestValidationError)
    async def invalid_request(_request: Request, error: RequestValidationError) -> JSONResponse:
        errors = jsonable_encoder(error.errors())
        return JSONResponse({"detail": errors, "message": _summary(errors)},
                            status_code=status.HTTP_422_UNPROCESSABLE_CONTENT)

    @app.exception_handler(ValidationError)
    async def invalid_stored_config(_request: Request, error: ValidationError) -> JSONResponse:
        # A league.yaml edited by hand into something invalid: say which field.
        errors = jsonable_encoder(error.errors(include_url=False))
        return JSONResponse({"detail": errors, "message": _summary(errors)},
                            status_code=status.HTTP_422_UNPROCESSABLE_CONTENT)

    for module in (jobs, pool, ratings, matrix, evaluations):
        app.include_router(module.router)
    return app


def serve(host: str = "127.0.0.1", port: int = 8000, root: Path | None = None) -> None:
    """Run the API with uvicorn; bound to the loopback interface unless told otherwise."""
    import uvicorn

    settings, created = settings_from_env(root)
    if created is not None:
        print(f"API token (saved to {created}, mode 0600): {settings.token.get_secret_value()}")
    uvicorn.run(create_app(settings), host=host, port=port)
