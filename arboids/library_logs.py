"""Where the libraries' own log lines go while a command runs.

Ray's and RLlib's warnings ("You are running SAC on the new API stack!", the `RLModule(config=...)`
deprecation, "Install gputil ...") and Python's warnings are about the libraries, which a user of
`arboids train` or `arboids league start` cannot act on. They are appended to a log file beside
the command's results; the terminal keeps the project's own progress and results, and shows them
too with `--verbose`.
"""

from __future__ import annotations

import logging
import logging.handlers
from pathlib import Path

LIBRARY_LOGGERS = ("ray", "ray.rllib", "ray.tune", "py.warnings")
LOG_FILE = "libraries.log"


class _LibraryFile(logging.FileHandler):
    """The file handler this module adds, told apart from the libraries' own handlers."""


class _Held(logging.handlers.MemoryHandler):
    """Records kept in memory until `route_library_logs` names their file."""


def hold_library_logs(verbose: bool = False) -> None:
    """Keep the libraries' records in memory, off the terminal unless `verbose`, until
    `route_library_logs` writes them to its file: `arboids league start` loads modules while it
    creates the league, before the league's directory (where the file goes) is made. Call it
    after Ray is imported."""
    _attach(_Held(capacity=10_000, flushLevel=logging.CRITICAL + 1), verbose)


def route_library_logs(directory: Path, verbose: bool = False) -> Path:
    """Append the libraries' log records (and any `hold_library_logs` kept) to
    `directory/libraries.log`, and print them only with `verbose`. Returns the file's path. Call
    it after Ray is imported: importing it sets up its loggers' terminal handlers, which this
    replaces."""
    path = Path(directory) / LOG_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    to_file = _LibraryFile(path, encoding="utf-8")
    to_file.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    held = {h for name in LIBRARY_LOGGERS for h in logging.getLogger(name).handlers
            if isinstance(h, _Held)}
    _attach(to_file, verbose)
    for handler in held:
        handler.setTarget(to_file)
        handler.close()  # writes what it kept to the file
    return path


def _attach(handler: logging.Handler, verbose: bool) -> None:
    """Make `handler` where the library loggers' records go, in place of an earlier command's."""
    logging.captureWarnings(True)  # Python's warnings become records of "py.warnings"
    for name in LIBRARY_LOGGERS:
        logger = logging.getLogger(name)
        for old in [h for h in logger.handlers if isinstance(h, (_LibraryFile, _Held))]:
            logger.removeHandler(old)
            if isinstance(old, _LibraryFile):  # a held one is emptied into the new file
                old.close()
        if not verbose:
            for other in list(logger.handlers):
                logger.removeHandler(other)
            logger.propagate = False
        if not _passes_on_to_another(logger):  # that one writes the record to the file
            logger.addHandler(handler)


def _passes_on_to_another(logger: logging.Logger) -> bool:
    """Whether `logger`'s records propagate to another of the library loggers."""
    while logger.propagate and logger.parent is not None:
        logger = logger.parent
        if logger.name in LIBRARY_LOGGERS:
            return True
    return False
