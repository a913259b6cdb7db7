"""Requests with a body: size capped and token checked before a byte of the body is read.

FastAPI reads and parses a request's body before it resolves the route's dependencies, so a
token check there would let anyone make the server read and parse whatever they send. This
middleware runs first, in this order: a Content-Length over `MAX_BODY_BYTES` is refused (413)
before anything else, so an oversize body is never even looked at; then a missing or wrong
bearer token (401, 403), still before reading; then the body is read up to the cap (413 once a
body sent without a length passes it), and handed on to the app. Every method but GET, HEAD and
OPTIONS is guarded, on every route that takes it; a request no route takes goes on to the
router, whose 404 or 405 reads no body either.
"""

from __future__ import annotations

import secrets
from collections.abc import Sequence

from fastapi import HTTPException, status
from fastapi.responses import JSONResponse
from starlette.datastructures import Headers
from starlette.routing import BaseRoute, Match
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from ..web import Settings

MAX_BODY_BYTES = 1 << 20  # a league config is a few KiB
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})


def check_token(settings: Settings, authorization: str | None) -> None:
    """401 without a bearer token, 403 with a wrong one (compared in constant time)."""
    scheme, _, token = (authorization or "").partition(" ")
    if scheme.lower() != "bearer" or not token.strip():
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, "a bearer token is required",
                            headers={"WWW-Authenticate": "Bearer"})
    expected = settings.token.get_secret_value().encode()
    if not secrets.compare_digest(token.strip().encode(), expected):
        raise HTTPException(status.HTTP_403_FORBIDDEN, "the bearer token is not valid")


def _check_length(content_length: str | None) -> None:
    if content_length is None:
        return
    if not content_length.isdigit():
        raise HTTPException(status.HTTP_400_BAD_REQUEST, "Content-Length must be a number")
    if int(content_length) > MAX_BODY_BYTES:
        raise _too_large()


def _too_large() -> HTTPException:
    return HTTPException(status.HTTP_413_CONTENT_TOO_LARGE,
                         f"the request body is larger than {MAX_BODY_BYTES:,} bytes")


async def _read_body(receive: Receive) -> bytes | None:
    """The whole body, at most MAX_BODY_BYTES of it; None if the client went away."""
    chunks, size = [], 0
    while True:
        message = await receive()
        if message["type"] == "http.disconnect":
            return None
        chunk = message.get("body", b"")
        size += len(chunk)
        if size > MAX_BODY_BYTES:
            raise _too_large()
        chunks.append(chunk)
        if not message.get("more_body", False):
            return b"".join(chunks)


class BodyGuard:
    """ASGI middleware guarding the requests that one of `routes` takes, unless their method
    is one of SAFE_METHODS."""

    def __init__(self, app: ASGIApp, settings: Settings, routes: Sequence[BaseRoute]):
        self.app = app
        self.settings = settings
        self.routes = routes

    def _guards(self, scope: Scope) -> bool:
        return (scope["type"] == "http" and scope["method"] not in SAFE_METHODS
                and any(route.matches(scope)[0] == Match.FULL for route in self.routes))

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if not self._guards(scope):
            await self.app(scope, receive, send)
            return
        headers = Headers(scope=scope)
        try:
            _check_length(headers.get("content-length"))
            check_token(self.settings, headers.get("authorization"))
            body = await _read_body(receive)
        except HTTPException as refusal:
            response = JSONResponse({"detail": refusal.detail}, refusal.status_code,
                                    headers=refusal.headers)
            await response(scope, receive, send)
            return
        if body is None:
            return  # nobody is left to answer

        sent = False

        async def replay() -> Message:
            # The body once, as read; after it, whatever the client sends (a disconnect).
            nonlocal sent
            if sent:
                return await receive()
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}

        await self.app(scope, replay, send)
