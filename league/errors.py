"""The league's refusals, and the one-line text that shows any error to a person or a client.

Shown text never carries a secret: the password of a URL is masked wherever it appears, and a
pydantic error is reduced to its fields and messages. Its `input` is dropped, because it can be a
whole config with its database URL, or a value (NaN, a lone surrogate) that JSON cannot carry.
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


# user:password@ in a URL, and a password given as a query parameter (libpq's conninfo allows it)
_URL_PASSWORD = re.compile(r"(?P<keep>[a-z][a-z0-9+.-]*://[^\s:/@]*:)[^\s@/]*@", re.IGNORECASE)
_QUERY_PASSWORD = re.compile(r"(?P<keep>[?&]password=)[^&\s]*", re.IGNORECASE)


def redact(text: str) -> str:
    """`text` with every URL password masked, made safe to encode as UTF-8 (and so JSON)."""
    text = _URL_PASSWORD.sub(r"\g<keep>***@", text)
    text = _QUERY_PASSWORD.sub(r"\g<keep>***", text)
    # A lone surrogate ("\ud800" from a JSON body) cannot be encoded: show it escaped instead.
    return text.encode("utf-8", "backslashreplace").decode("utf-8")


def field_errors(errors: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """pydantic's error dicts reduced to where and what (loc, msg, type): never the input."""
    return [{"loc": [redact(part) if isinstance(part, str) else part for part in error["loc"]],
             "msg": redact(error["msg"]), "type": error["type"]} for error in errors]


def summary(errors: Iterable[Mapping[str, Any]]) -> str:
    """'phases.0.side: Input should be ...; ...': one line naming each field."""
    return "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in field_errors(errors))


def describe(error: BaseException) -> str:
    """One line for a person: a validation error as its fields, anything else as its message."""
    if isinstance(error, ValidationError):
        return summary(error.errors(include_url=False))
    return redact(" ".join(str(error).split()) or type(error).__name__)
