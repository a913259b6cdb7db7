"""One writer per league: a lock file in the league directory names the process holding it.

Whatever changes a league's files or rows beyond a single request holds `league_lock`: creating
it, running its phases, filling its matrix, evaluating, probing, importing. A second writer is
refused at once with `LeagueLocked`, which names the holder.

The file `writer.lock` holds one record, `<pid> <host>`, and is emptied on release. A record
whose process is gone is stale and is taken over: on this host that is a pid no longer alive (or a zombie).
A record written on another host is never judged from here (its pid means nothing here); if
that process is gone, delete the file. Every read-modify-write of the record happens under
`flock` on the file, so two processes that find the same stale record cannot both take it.

The API hands a job's lock to the job: it takes the lock, starts the job's process with
`HANDOVER_ENV` set to its own pid, and names the job's pid in the record (`hand_over`). The
job's own `league_lock` takes over a record naming the process that handed it over, so the
league is never unlocked between the request and the job.
"""

from __future__ import annotations

import fcntl
import os
import socket
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from .errors import Conflict

LOCK_FILE = "writer.lock"
HANDOVER_ENV = "ARBOIDS_LEAGUE_LOCK_FROM"


class LeagueLocked(Conflict):
    """Another process (or another request of this one) is writing the league."""


@dataclass(frozen=True)
class Holder:
    pid: int
    host: str

    @classmethod
    def this_process(cls) -> Holder:
        return cls(os.getpid(), socket.gethostname())

    def is_alive(self) -> bool:
        if self.host != socket.gethostname():
            return True  # cannot be checked from here
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            pass  # it exists, under another user
        return not _is_zombie(self.pid)

    def __str__(self) -> str:
        return f"pid {self.pid} on {self.host}"


def _is_zombie(pid: int) -> bool:
    """Killed but not reaped yet by its parent (as a job is until the API's watcher waits for
    it): it writes nothing more. Known from /proc on Linux; elsewhere taken as alive."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rpartition(")")[2].split()[:1] == ["Z"]


# The server's threads share one pid, so the record alone cannot tell two requests apart.
_held: set[Path] = set()
_held_guard = threading.Lock()


@contextmanager
def league_lock(directory: Path) -> Iterator[None]:
    """Hold the writer lock of the league in `directory` (which must exist) for the block."""
    directory = Path(directory).resolve()
    _acquire(directory)
    try:
        yield
    finally:
        _release(directory)


def hand_over(directory: Path, pid: int) -> None:
    """Name process `pid` of this host as the holder of a lock this process holds."""
    directory = Path(directory).resolve()
    with _held_guard, _record(directory) as record:
        if _read(record) == Holder.this_process():
            _write(record, Holder(pid, socket.gethostname()))
        _held.discard(directory)


def _acquire(directory: Path) -> None:
    me = Holder.this_process()
    with _held_guard:
        if directory in _held:
            raise LeagueLocked(f"league {directory.name!r} is being written by another request "
                               f"of this process ({me}); try again when it is done")
        with _record(directory) as record:
            holder = _read(record)
            if holder not in (None, me) and holder.is_alive():
                if not _handed_to_me(holder):
                    raise LeagueLocked(
                        f"league {directory.name!r} is being written by {holder} (a league run, "
                        f"matrix fill, evaluation, probe or import); try again when it is done, "
                        f"or, if that process is gone, delete {LOCK_FILE} in the league directory")
                os.environ.pop(HANDOVER_ENV)  # a hand-over is taken once, and not passed on
            _write(record, me)
        _held.add(directory)


def _handed_to_me(holder: Holder) -> bool:
    return (os.environ.get(HANDOVER_ENV) == str(holder.pid)
            and holder.host == socket.gethostname())


def _release(directory: Path) -> None:
    with _held_guard:
        _held.discard(directory)
        if not directory.is_dir():
            return  # a creation that failed removed the directory, lock file and all
        with _record(directory) as record:
            if _read(record) == Holder.this_process():
                _write(record, None)


@contextmanager
def _record(directory: Path) -> Iterator[TextIO]:
    """The lock file, flocked for one read-modify-write (unlocked when closed)."""
    descriptor = os.open(directory / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    with os.fdopen(descriptor, "r+", encoding="utf-8") as record:
        fcntl.flock(record, fcntl.LOCK_EX)
        yield record


def _read(record: TextIO) -> Holder | None:
    record.seek(0)
    pid, _, host = record.read().strip().partition(" ")
    # Empty is free; anything unreadable is a record cut short by a crash, also free.
    return Holder(int(pid), host) if pid.isdigit() and host else None


def _write(record: TextIO, holder: Holder | None) -> None:
    record.seek(0)
    record.truncate()
    if holder is not None:
        record.write(f"{holder.pid} {holder.host}\n")
    record.flush()
    os.fsync(record.fileno())
