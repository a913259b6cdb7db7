"""The FastAPI application: routers, error handlers, and `serve()` for `arboids serve`."""

from __future__ import annotations

from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI, Request, status
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from .. import dashboard
from ..errors import LeagueError, field_errors, summary
from ..services import leagues
from ..web import Settings, public_error, settings_from_env
from .guard import BodyGuard
from .headers import SecurityHeaders
from .routes import ensembles, episodes, evaluations, jobs, matrix, pool, ratings


def create_app(settings: Settings) -> FastAPI:
    @asynccontextmanager
    async def lifespan(_app: FastAPI):
        yield
        leagues.close_databases()

    # No /docs or /redoc: FastAPI's pages load their scripts from a CDN, and Swagger's
    # Authorize box would hand the token to them. The document itself is /openapi.json.
    app = FastAPI(title="ARBoids league", version="1", lifespan=lifespan, docs_url=None,
                  redoc_url=None,
                  description="Adversarial league of ARBoids defenders and attackers. GET "
                  "requests are open; every POST and DELETE needs `Authorization: Bearer <token>`. "
                  "The web dashboard is at `/`.")
    app.state.settings = settings

    # The handlers are plain functions, so Starlette runs them in its thread pool: the text they
    # clean can be as long as a request body, and must never hold up the event loop.
    @app.exception_handler(LeagueError)
    def league_error(_request: Request, error: LeagueError) -> JSONResponse:
        code, detail = public_error(error, settings)
        return JSONResponse({"detail": detail}, status_code=code)

    @app.exception_handler(RequestValidationError)
    def invalid_request(_request: Request, error: RequestValidationError) -> JSONResponse:
        # Never the rejected input: it may be NaN or a lone surrogate, which JSON cannot carry.
        errors = field_errors(error.errors())
        return JSONResponse({"detail": errors, "message": summary(errors)},
                            status_code=status.HTTP_422_UNPROCESSABLE_CONTENT)

    for module in (jobs, pool, ratings, matrix, episodes, evaluations, ensembles):
        app.include_router(module.router)
    dashboard.mount(app)
    app.add_middleware(BodyGuard, settings=settings, routes=app.router.routes)
    app.add_middleware(SecurityHeaders)  # added last, so outermost: the guard's refusals too
    return app


def serve(host: str = "127.0.0.1", port: int = 8000, root: Path | None = None) -> None:
    """Run the API with uvicorn; bound to the loopback interface unless told otherwise."""
    import uvicorn

    settings, created = settings_from_env(root)
    if created is not None:
        print(f"API token (saved to {created}, mode 0600): {settings.token.get_secret_value()}")
    uvicorn.run(create_app(settings), host=host, port=port)
