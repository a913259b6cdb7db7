"""One writer per league: a lock file in the league directory names the process holding it.

Whatever changes a league's files or rows beyond a single request holds `league_lock`: creating
it, running its phases, filling its matrix, evaluating, probing, importing. A second writer is
refused at once with `LeagueLocked`, which names the holder's job (never its pid or host).

The file `writer.lock` holds one record, `<pid> <host>` or `<pid> <host> <job id>` when the
writer is a league job, and is emptied on release. A record whose process is gone is stale and
is taken over: on this host that is a pid no longer alive (or a zombie). A record written on
another host is never judged from here (its pid means nothing here); the job service frees the
record of a job it finds ended (`release_job`), and otherwise, if that process is gone, delete
the file. Every read-modify-write of the record happens under `flock` on the file, so two
processes that find the same stale record cannot both take it.

A job's lock is taken when the job is queued, so the league is never unlocked between the
request and the job: the process queueing it names the job in its record (`hand_over`), then,
once the worker's process is known on this host, that process. The worker's own
`league_lock(directory, job=...)` takes over a record naming its job, wherever it runs. Only one
worker can be running a job (the job service claims the row first), so only one takes it over.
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


class LeagueLocked(Conflict):
    """Another process (or another request of this one) is writing the league."""


@dataclass(frozen=True)
class Holder:
    pid: int
    host: str
    job: str | None = None  # the league job this process writes for

    @classmethod
    def this_process(cls, job: str | None = None) -> Holder:
        return cls(os.getpid(), socket.gethostname(), job)

    def is_process(self, other: Holder) -> bool:
        return (self.pid, self.host) == (other.pid, other.host)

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
def league_lock(directory: Path, job: str | None = None) -> Iterator[None]:
    """Hold the writer lock of the league in `directory` (which must exist) for the block;
    `job`: the league job this process runs, which may take over the lock handed to it."""
    directory = Path(directory).resolve()
    _acquire(directory, job)
    try:
        yield
    finally:
        _release(directory, job)


def hand_over(directory: Path, job: str, pid: int | None = None) -> None:
    """Hand a lock to `job`: name it in the record this process holds (and stop holding it
    here), or, with `pid`, name the job's worker process on this host in a record naming the
    job. Does nothing once the record names anyone else (the worker took it, or ended)."""
    directory = Path(directory).resolve()
    me = Holder.this_process()
    with _held_guard, _record(directory) as record:
        holder = _read(record)
        if holder is not None and holder.is_process(me) and holder.job in (None, job):
            _write(record, Holder(me.pid if pid is None else pid, me.host, job))
        _held.discard(directory)


def release_job(directory: Path, job: str) -> None:
    """Free a record naming `job`, which the job service knows has ended (its worker may have
    died on another host, or before it could take the lock)."""
    directory = Path(directory).resolve()
    if not directory.is_dir():
        return
    with _record(directory) as record:
        holder = _read(record)
        if holder is not None and holder.job == job:
            _write(record, None)


def _acquire(directory: Path, job: str | None) -> None:
    me = Holder.this_process(job)
    with _held_guard:
        if directory in _held:
            raise LeagueLocked(f"another request is writing league {directory.name!r}; try "
                               f"again when it is done")
        with _record(directory) as record:
            holder = _read(record)
            # Free, or this process's own plain record, or the record handed to our job: ours.
            # A record naming another job is that job's, even when this process queued it.
            ours = holder is None or (holder.job is None and holder.is_process(me)) or (
                job is not None and holder.job == job)
            if not ours and holder.is_alive():
                raise LeagueLocked(_refusal(directory.name, holder))
            _write(record, me)
        _held.add(directory)


def _refusal(league: str, holder: Holder) -> str:
    """Why a writer is refused, naming the job that holds the league, never a pid or a host:
    the message reaches clients of the API, which the server's processes are none of."""
    if holder.job is not None:
        return (f"another job is writing league {league!r} (job {holder.job}); try again when "
                f"it has ended, or cancel it")
    return (f"another process is writing league {league!r} (an import, or the league's "
            f"creation); try again when it is done, or, if that process is gone, delete "
            f"{LOCK_FILE} in the league directory (it names the process)")


def _release(directory: Path, job: str | None) -> None:
    with _held_guard:
        _held.discard(directory)
        if not directory.is_dir():
            return  # a creation that failed removed the directory, lock file and all
        with _record(directory) as record:
            if _read(record) == Holder.this_process(job):  # not a record handed over meanwhile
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
    pid, host, job = (record.read().split() + [None, None, None])[:3]
    # Empty is free; anything unreadable is a record cut short by a crash, also free.
    return Holder(int(pid), host, job) if pid and pid.isdigit() and host else None


def _write(record: TextIO, holder: Holder | None) -> None:
    record.seek(0)
    record.truncate()
    if holder is not None:
        record.write(" ".join(str(part) for part in (holder.pid, holder.host, holder.job)
                              if part is not None) + "\n")
    record.flush()
    os.fsync(record.fileno())
