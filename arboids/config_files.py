"""The one reader of YAML config files: league configs, a league's stored league.yaml, and
training configs alike.

`yaml.safe_load` builds plain data only (no `!!python/...` tags), but it still expands aliases:
a few hundred bytes of aliases of aliases ("billion laughs") become billions of nodes, and an
alias inside its own anchor is a cycle that every later walk recurses into forever. No config
needs an alias, so this reader refuses them, and it bounds the file's size and how deeply its
collections nest, so that nothing after it (pydantic, the checks below) can run out of stack.
Every value is then checked for what no field should take.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml

MAX_CONFIG_BYTES = 1024 * 1024  # as much as the API takes in a request body
MAX_DEPTH = 32  # nested mappings and lists; the configs that ship nest 4 deep
MAX_INTEGER = 2**31 - 1  # PostgreSQL's INTEGER, where a league's counts and seeds are stored


class ConfigError(ValueError):
    """A config file that cannot be read, is not YAML, or holds something no field accepts."""


class _PlainLoader(yaml.SafeLoader):
    """safe_load's loader, refusing aliases and collections nested beyond MAX_DEPTH."""

    def __init__(self, stream: str, name: str) -> None:
        super().__init__(stream)
        self.name = name  # what error marks call the file, instead of "<unicode string>"
        self._depth = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            raise yaml.composer.ComposerError(
                None, None, "aliases (*name) are not allowed in a config; write the value out",
                self.peek_event().start_mark)
        if self._depth >= MAX_DEPTH:
            raise yaml.composer.ComposerError(
                None, None, f"collections nest more than {MAX_DEPTH} deep",
                self.peek_event().start_mark)
        self._depth += 1
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def plain_value_problems(data: Any, where: str = "") -> list[str]:
    """What in a config document no field should take: non-finite numbers (NaN, .inf, 1e400),
    integers beyond MAX_INTEGER, and text that cannot be written back as UTF-8 (a lone
    surrogate). Checked over the whole document, the env and training sections included."""
    if isinstance(data, dict):
        # A key is shown escaped: a lone surrogate in a message would itself be unencodable.
        return [problem for key, value in data.items()
                for problem in (plain_value_problems(key, where) + plain_value_problems(
                    value, f"{where}{str(key).encode('utf-8', 'backslashreplace').decode()}."))]
    if isinstance(data, list):
        return [problem for index, value in enumerate(data)
                for problem in plain_value_problems(value, f"{where}{index}.")]
    field = where.rstrip(".") or "the document"
    if isinstance(data, float) and not math.isfinite(data):
        return [f"{field}: {data} is not a finite number"]
    if isinstance(data, int) and not isinstance(data, bool) and abs(data) > MAX_INTEGER:
        return [f"{field}: integers must be at most {MAX_INTEGER:,} in size"]
    if isinstance(data, str):
        try:
            data.encode("utf-8")
        except UnicodeEncodeError:
            return [f"{field}: the text is not valid Unicode (a lone surrogate)"]
    return []


def read_config_mapping(path: str | Path, what: str, shown: str | None = None,
                        empty_is_defaults: bool = False) -> dict:
    """The mapping in the YAML file at `path`, checked as above.

    `what` names the config in messages ("a league config"), `shown` the file (default its
    path). An empty file is refused, or read as {} with `empty_is_defaults`. Raises
    `ConfigError`, one line naming the file, for anything else that is not a plain mapping.
    """
    shown = str(path) if shown is None else shown
    try:
        with open(path, "rb") as handle:
            raw = handle.read(MAX_CONFIG_BYTES + 1)
        text = raw.decode("utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"{shown}: cannot read it ({getattr(error, 'strerror', None) or error})") \
            from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigError(f"{shown}: larger than {MAX_CONFIG_BYTES:,} bytes; a config is far "
                          f"smaller")
    loader = _PlainLoader(text, shown)
    try:
        data = loader.get_single_data()
    except yaml.YAMLError as error:  # malformed, an alias, or a tag safe_load refuses
        raise ConfigError(f"{shown}: not valid YAML: {' '.join(str(error).split())}") from None
    finally:
        loader.dispose()
    if data is None and empty_is_defaults:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{shown}: {what} must be a mapping, got "
                          f"{'an empty file' if data is None else type(data).__name__}")
    problems = plain_value_problems(data)
    if problems:
        raise ConfigError(f"{shown}: {'; '.join(problems)}")
    return data
