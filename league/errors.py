"""The league's refusals, and the one-line text that shows any error to a person or a client.

Shown text never carries a secret: the password of a URL is masked wherever it appears, and a
pydantic error is reduced to its fields and messages. Its `input` is dropped, because it can be a
whole config with its database URL, or a value (NaN, a lone surrogate) that JSON cannot carry.

Error text can echo a client's input (a 1 MiB body's dict key, a config name), so every pattern
here runs in linear time on any text, and every shown piece is cut to a bounded length.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from typing import Any

from pydantic import ValidationError


class LeagueError(Exception):
    """A request that cannot be carried out; the message says why."""


class NotFound(LeagueError):
    pass


class Conflict(LeagueError):
    pass


class InvalidLeague(Conflict):
    """A league whose stored league.yaml no longer validates (edited by hand)."""


class Unavailable(LeagueError):
    """A league whose database cannot be reached or read: down, not a database, or missing."""


# user:password@ after a URL's "://", and a password given as a query parameter (libpq's conninfo
# allows it). Neither names the scheme: a pattern that started at every letter of a long word and
# scanned it for "://" backtracked quadratically. A failed match from one "://" stops at the next
# "/", so the scans from successive "://" never overlap and the whole pass is linear.
# The password runs to the last "@" before the host, so that one holding a raw "@" is masked
# whole.
_URL_PASSWORD = re.compile(r"(?P<keep>://[^\s:/@]*:)[^\s/]*@")
_QUERY_PASSWORD = re.compile(r"(?P<keep>[?&]password=)[^&\s]*", re.IGNORECASE)

MAX_FIELD_CHARS = 80     # one part of an error's location (a dict key can be a megabyte)
MAX_MESSAGE_CHARS = 400  # one message
MAX_SUMMARY_CHARS = 2000  # all of a request's messages on one line


def clip(text: str, limit: int) -> str:
    """`text` cut to `limit` characters, marking the cut."""
    return text if len(text) <= limit else text[:limit - 1] + "…"


def redact(text: str, limit: int | None = None) -> str:
    """`text` with every URL password masked, then cut to `limit`, made safe to encode as UTF-8.

    The masking runs before the cut, so that a cut inside a URL cannot leave half a password.
    """
    text = _URL_PASSWORD.sub(r"\g<keep>***@", text)
    text = _QUERY_PASSWORD.sub(r"\g<keep>***", text)
    if limit is not None:
        text = clip(text, limit)
    # A lone surrogate ("\ud800" from a JSON body) cannot be encoded: show it escaped instead.
    return text.encode("utf-8", "backslashreplace").decode("utf-8")


def field_errors(errors: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """pydantic's error dicts reduced to where and what (loc, msg, type): never the input."""
    return [{"loc": [redact(part, MAX_FIELD_CHARS) if isinstance(part, str) else part
                     for part in error["loc"]],
             "msg": redact(error["msg"], MAX_MESSAGE_CHARS), "type": error["type"]}
            for error in errors]


def summary(errors: Iterable[Mapping[str, Any]]) -> str:
    """'phases.0.side: Input should be ...; ...': one line naming each field."""
    text = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in field_errors(errors))
    return clip(text, MAX_SUMMARY_CHARS)


def describe(error: BaseException) -> str:
    """One line for a person: a validation error as its fields, anything else as its message."""
    if isinstance(error, ValidationError):
        return summary(error.errors(include_url=False))
    return redact(" ".join(str(error).split()) or type(error).__name__, MAX_MESSAGE_CHARS)
