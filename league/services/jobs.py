"""League jobs: long operations that write a league, run in the background and tracked in a row."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ..errors import LeagueError, NotFound, describe
from ..lock import HANDOVER_ENV, hand_over, league_lock
from ..storage import repository
from ..storage.models import Job
from . import Progress
from .leagues import LeagueHandle, list_leagues, open_league

JOBS_DIR = "jobs"
JOB_ID_PATTERN = r"^[0-9a-f]{32}$"


def submit_job(league: LeagueHandle, kind: str, args: list[str]) -> Job:
    """Run `python -m arboids.league.cli <kind> <args>` in the background, tracked as a Job.

    Every job writes the league, so it needs the league's lock: taken here (a second writer is
    refused with `LeagueLocked`) and handed to the job's process, which holds it until it ends.
    The process reports its progress into the job's row; its output goes to `jobs/<id>.log`.
    """
    with league_lock(league.directory):
        with league.sessions.begin() as session:
            job = repository.create_job(session=session, league_id=league.league_id, kind=kind,
                                        message="queued")
        log_path = league.directory / JOBS_DIR / f"{job.id}.log"
        log_path.parent.mkdir(parents=True, exist_ok=True)
        command = [sys.executable, "-m", "arboids.league.cli", kind, *args,
                   "--root", str(league.config.root), "--league", league.name, "--job", job.id]
        try:
            with open(log_path, "wb") as log:
                process = subprocess.Popen(
                    command, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                    start_new_session=True, env={**os.environ, HANDOVER_ENV: str(os.getpid())})
        except OSError as error:
            with league.sessions.begin() as session:
                repository.update_job(session=session, job=session.merge(job), status="failed",
                                      message=f"could not start: {error.strerror}")
            raise
        hand_over(league.directory, process.pid)
    with league.sessions.begin() as session:
        job = repository.update_job(session=session, job=session.merge(job), pid=process.pid)
    threading.Thread(target=_watch_job, args=(league, job.id, process), daemon=True).start()
    return job


def _watch_job(league: LeagueHandle, job_id: str, process: subprocess.Popen) -> None:
    """Reap the job's process; a process that died without reporting its end marks it failed."""
    code = process.wait()
    with league.sessions.begin() as session:
        job = repository.get_job(session=session, job_id=job_id)
        if job.status in ("queued", "running"):
            repository.update_job(session=session, job=job, status="failed",
                                  message=f"the job's process exited with code {code} before "
                                  f"finishing; see {JOBS_DIR}/{job_id}.log")


def get_job(league: LeagueHandle, job_id: str) -> Job:
    with league.sessions() as session:
        job = repository.get_job(session=session, job_id=job_id)
    if job is None or job.league_id != league.league_id:
        raise NotFound(f"league {league.name!r} has no job {job_id!r}")
    return job


def find_job(root: Path, job_id: str) -> tuple[LeagueHandle, Job]:
    """The job with this id in any league under `root`."""
    if not re.fullmatch(JOB_ID_PATTERN, job_id):
        raise NotFound(f"no job {job_id!r}")
    for name in list_leagues(root):
        try:
            league = open_league(root, name)
        except LeagueError:
            continue  # a league without rows yet cannot hold the job
        with league.sessions() as session:
            job = repository.get_job(session=session, job_id=job_id)
        if job is not None and job.league_id == league.league_id:
            return league, job
    raise NotFound(f"no job {job_id!r}")


@contextmanager
def writing(league: LeagueHandle, job_id: str | None = None) -> Iterator[Progress]:
    """Be the league's one writer for the block: hold its lock (`LeagueLocked` if another
    process holds it) and track the block in job `job_id`, as `running_job` does."""
    with running_job(league, job_id) as report, league_lock(league.directory):
        yield report


@contextmanager
def running_job(league: LeagueHandle, job_id: str | None,
                min_interval_s: float = 1.0) -> Iterator[Progress]:
    """Track the work inside the block in job `job_id` (if given); yields a progress reporter.

    The job is running while the block runs, then succeeded, or failed with the error's message.
    Progress is written at most once per `min_interval_s`, so a tight loop does not hammer the DB.
    """
    if job_id is None:
        yield lambda fraction, message: None
        return
    get_job(league, job_id)
    last_write = 0.0

    def update(**fields) -> None:
        with league.sessions.begin() as session:
            job = repository.get_job(session=session, job_id=job_id)
            repository.update_job(session=session, job=job, **fields)

    def report(fraction: float, message: str) -> None:
        nonlocal last_write
        if time.monotonic() - last_write >= min_interval_s:
            update(progress=fraction, message=message)
            last_write = time.monotonic()

    update(status="running", pid=os.getpid(), message="running")
    try:
        yield report
    except BaseException as error:
        # The message is served by open GETs: one line, no passwords, no server folders.
        message = describe(error).replace(str(league.config.root.resolve()), "<root>")
        update(status="failed", message=f"{type(error).__name__}: {message}"[:1000])
        raise
    update(status="succeeded", progress=1.0, message="done")


def list_jobs(league: LeagueHandle) -> list[Job]:
    """The league's jobs, newest first."""
    with league.sessions() as session:
        return repository.list_jobs(session=session, league_id=league.league_id)
