"""Where the libraries' own log lines go while a command runs.

Ray's and RLlib's warnings ("You are running SAC on the new API stack!", the `RLModule(config=...)`
deprecation, "Install gputil ...") and Python's warnings are about the libraries, which a user of
`arboids train` or `arboids league start` cannot act on. They are appended to a log file beside
the command's results; the terminal keeps the project's own progress and results, and shows them
too with `--verbose`.
"""

from __future__ import annotations

import logging
from pathlib import Path

LIBRARY_LOGGERS = ("ray", "ray.rllib", "ray.tune", "py.warnings")
LOG_FILE = "libraries.log"


class _LibraryFile(logging.FileHandler):
    """The file handler this module adds, told apart from the libraries' own handlers."""


def route_library_logs(directory: Path, verbose: bool = False) -> Path:
    """Append the libraries' log records to `directory/libraries.log`, and print them only with
    `verbose`. Returns the file's path. Call it after Ray is imported: importing it sets up its
    loggers' terminal handlers, which this replaces."""
    path = Path(directory) / LOG_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    to_file = _LibraryFile(path, encoding="utf-8")
    to_file.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    logging.captureWarnings(True)  # Python's warnings become records of "py.warnings"
    for name in LIBRARY_LOGGERS:
        logger = logging.getLogger(name)
        for handler in [h for h in logger.handlers if isinstance(h, _LibraryFile)]:
            logger.removeHandler(handler)  # an earlier command's file, in the same process
            handler.close()
        if not verbose:
            for handler in list(logger.handlers):
                logger.removeHandler(handler)
            logger.propagate = False
        if not _passes_on_to_another(logger):  # that one writes the record to the file
            logger.addHandler(to_file)
    return path


def _passes_on_to_another(logger: logging.Logger) -> bool:
    """Whether `logger`'s records propagate to another of the library loggers."""
    while logger.propagate and logger.parent is not None:
        logger = logger.parent
        if logger.name in LIBRARY_LOGGERS:
            return True
    return False
