"""Checkpoint files on local disk, written so that nothing half-written is ever visible.

A file or directory is built under a temporary name next to its destination and moved into
place with `os.replace`, which is atomic on one filesystem. Files brought in from outside are
copied as regular files only, never as links.
"""

from __future__ import annotations

import os
import shutil
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def atomic_write_text(path: Path, text: str) -> None:
    """Write `text` to `path` via a temporary file and `os.replace`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


@contextmanager
def atomic_directory(path: Path) -> Iterator[Path]:
    """Yield a staging directory that becomes `path` when the block ends without error.

    Refuses to replace an existing `path`; on error the staging directory is removed.
    """
    if path.exists():
        raise FileExistsError(f"{path} already exists")
    path.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"))
    try:
        yield staging
        os.replace(staging, path)
    finally:
        if staging.exists():
            shutil.rmtree(staging)


def copy_regular_file(source: Path, destination: Path) -> None:
    """Copy the bytes of the regular file `source`; a link (never followed) or a device, FIFO or
    directory is refused with ValueError. The file is opened once, so what is checked is what
    is copied, even if `source` is swapped for a link meanwhile."""
    try:
        descriptor = os.open(source, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except OSError as error:
        if os.path.islink(source):
            raise ValueError(f"{source.name} is a link, not a regular file") from None
        raise ValueError(f"{source.name}: {error.strerror}") from None
    with os.fdopen(descriptor, "rb") as reader:
        if not stat.S_ISREG(os.fstat(reader.fileno()).st_mode):
            raise ValueError(f"{source.name} is not a regular file")
        with open(destination, "xb") as writer:
            shutil.copyfileobj(reader, writer)


def is_staging(path: Path) -> bool:
    """Leftovers of an interrupted write are hidden temporary names."""
    return path.name.startswith(".") and path.name.endswith(".tmp")
