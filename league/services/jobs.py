"""League jobs: typed rows (`domain.jobs`) that a worker runs, here or on the Ray cluster.

A job's life: `create_job` writes its row (queued) and takes the league's writer lock for it;
`submit_job` then starts its worker, a local process (`python -m arboids.league.cli worker ID`)
or, when `RAY_ADDRESS` is set, the same command as a Ray job through Ray's job-submission API.
The worker (`run_job`) claims the row (running), takes over the lock, runs the job, writes its
progress and log tail, and ends the row succeeded, failed or cancelled. A foreground CLI command
is the same thing without the extra process: it creates the row and runs it at once.

Nothing waits on a worker to notice that it died: reading a job (`get_job`, `list_jobs`,
`find_job`) judges every active one, by its pid for a local worker and by Ray's status for a
Ray job, and marks a dead one failed with the reason, releasing the lock it held.
"""

from __future__ import annotations

import os
import re
import shlex
import signal
import socket
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from pydantic import ValidationError

from ..domain.jobs import (
    ACTIVE,
    FINAL,
    Evaluate,
    Exploit,
    FillMatrix,
    JobParams,
    RunPhases,
    read_params,
    stored_params,
)
from ..errors import (
    MAX_MESSAGE_CHARS,
    Conflict,
    LeagueError,
    NotFound,
    describe,
    redact,
)
from ..lock import Holder, hand_over, league_lock, release_job
from ..storage import repository
from ..storage.models import Job
from . import Progress
from .evaluations import check_evaluation
from .leagues import LeagueHandle, list_leagues, open_league
from .pool import get_member, learned_member

JOBS_DIR = "jobs"
JOB_ID_PATTERN = r"^[0-9a-f]{32}$"
RAY_ADDRESS_ENV = "RAY_ADDRESS"
RAY_ID_PREFIX = "arboids-"  # a Ray job's submission id is this prefix and the job's id
_TERMINAL_CODES = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")  # colours in Ray's task error text
LOG_TAIL_LINES = 20
STOP_WAIT_S = 10.0  # how long a cancel waits for the worker to end before it kills it


class JobCancelled(Exception):
    """Raised in a worker when it is asked to stop (SIGTERM: a cancel, or Ray stopping it)."""


# --- creating and starting jobs ------------------------------------------------------------


def create_job(league: LeagueHandle, params: JobParams, runner: str = "local") -> Job:
    """Queue a job: check its parameters against the league, write its row and hand the league's
    writer lock to it (`LeagueLocked` if the league is being written)."""
    _check_params(league, params)
    _judge_active(league)  # a dead job's lock is released before this one asks for it
    with league_lock(league.directory):
        with league.sessions.begin() as session:
            job = repository.create_job(session=session, league_id=league.league_id,
                                        kind=params.kind, params=stored_params(params),
                                        runner=runner, message="queued")
        hand_over(league.directory, job.id)
    return job


def submit_job(league: LeagueHandle, params: JobParams) -> Job:
    """Queue a job and start its worker in the background: on the Ray cluster at `RAY_ADDRESS`
    when it is set, else as a local process."""
    runner = "ray" if os.environ.get(RAY_ADDRESS_ENV) else "local"
    job = create_job(league, params, runner)
    try:
        if runner == "ray":
            _submit_to_ray(league, job)
        else:
            _start_process(league, job)
    except Exception as error:
        _end(league, job.id, "failed", f"could not start its worker: {describe(error)}")
        raise LeagueError(f"job {job.id} could not start its worker: "
                          f"{_public(league, describe(error))}") from error
    return get_job(league, job.id)


def _check_params(league: LeagueHandle, params: JobParams) -> None:
    """Refuse now, not in the worker, what names something the league does not have."""
    match params:
        case Evaluate(member=member, against=against):
            check_evaluation(league, member, against)
        case Exploit(defender=defender, start=start):
            if get_member(league, defender).side != "defender":
                raise LeagueError(f"{defender!r} is not a defender: the exploit probe needs a defender")
            if start is not None:
                learned_member(league, start, "attacker")


def worker_command(league: LeagueHandle, job_id: str) -> list[str]:
    """The worker's command line, the same here and on the cluster (whose nodes run the same
    installation: the same image in docker compose)."""
    return [sys.executable, "-m", "arboids.league.cli", "worker", job_id,
            "--root", str(league.config.root.resolve()), "--league", league.name]


def log_path(league: LeagueHandle, job_id: str) -> Path:
    return league.directory / JOBS_DIR / f"{job_id}.log"


def _start_process(league: LeagueHandle, job: Job) -> None:
    path = log_path(league, job.id)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "ab") as log:
        # A session of its own: a cancel stops the worker and whatever it started, nothing else.
        process = subprocess.Popen(worker_command(league, job.id), stdin=subprocess.DEVNULL,
                                   stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    hand_over(league.directory, job.id, pid=process.pid)
    with league.sessions.begin() as session:
        repository.update_job(session=session, job_id=job.id, only_if=ACTIVE, pid=process.pid,
                              host=socket.gethostname())
    # Only reaps the process, so that it does not stay a zombie: its row is judged when read.
    threading.Thread(target=process.wait, daemon=True).start()


def _ray_client():
    from ray.job_submission import JobSubmissionClient

    # RAY_ADDRESS (the cluster, whose head tells where its job API is) or RAY_API_SERVER_ADDRESS.
    return JobSubmissionClient()


def _submit_to_ray(league: LeagueHandle, job: Job) -> None:
    _ray_client().submit_job(entrypoint=shlex.join(worker_command(league, job.id)),
                             submission_id=RAY_ID_PREFIX + job.id)


# --- running a job (the worker) ----------------------------------------------------------


def run_job(league: LeagueHandle, job_id: str, on_progress: Progress | None = None,
            min_interval_s: float = 1.0):
    """Run the queued job `job_id` in this process, to its end; returns what its kind returns
    (rounds played, an `Evaluation`, an exploit result, or None for the phases).

    Progress goes to `on_progress` at every step and into the row at most once per
    `min_interval_s`. A SIGTERM (a cancel) ends the job cancelled; an error ends it failed with
    the error's message; either way the lock is released and the league stays resumable.
    """
    job = get_job(league, job_id)
    params = read_params(job.kind, job.params)
    with league.sessions.begin() as session:
        claimed = repository.update_job(session=session, job_id=job_id, only_if=("queued",),
                                        status="running", pid=os.getpid(),
                                        host=socket.gethostname(), message="running")
    if not claimed:
        raise Conflict(f"job {job_id} is {get_job(league, job_id).status}, not queued: "
                       f"a job runs once")
    last_write = 0.0

    def report(fraction: float, message: str) -> None:
        nonlocal last_write
        if on_progress is not None:
            on_progress(fraction, message)
        if time.monotonic() - last_write >= min_interval_s:
            with league.sessions.begin() as session:
                repository.update_job(session=session, job_id=job_id, only_if=("running",),
                                      progress=fraction, message=_public(league, message),
                                      log_tail=_log_tail(league, job_id))
            last_write = time.monotonic()

    try:
        with _stop_on_sigterm(), league_lock(league.directory, job=job_id):
            result = _run(league, params, report)
    except BaseException as error:
        cancelled = isinstance(error, JobCancelled | KeyboardInterrupt)
        _end(league, job_id, "cancelled" if cancelled else "failed",
             "cancelled" if cancelled else failure_message(error))
        if not cancelled:  # after the end, so that the row's log tail never holds it
            _log_traceback(league, job_id)
        raise
    _end(league, job_id, "succeeded", "done", progress=1.0)
    return result


def _run(league: LeagueHandle, params: JobParams, report: Progress):
    # The heavy modules are imported once the lock is held: a refused job fails before RLlib loads.
    from .evaluations import evaluate
    from .matrix import play_matrix
    from .ratings import update_ratings

    match params:
        case RunPhases():
            from ..phases import run_league

            return run_league(league, report)
        case FillMatrix(episodes=episodes):
            played = play_matrix(league, episodes=episodes, progress=report)
            update_ratings(league)
            return played
        case Evaluate(member=member, against=against):
            result = evaluate(league, member, against, report)
            if not result.scripted:  # a scripted attacker's episodes are stored nowhere
                update_ratings(league)  # its matches are evaluation matches like any other
            return result
        case Exploit(defender=defender, steps=steps, seeds=seeds, every=every, start=start):
            from ..probe import run_exploit

            return run_exploit(league, defender, steps, seeds, every, start, report)


@contextmanager
def _stop_on_sigterm() -> Iterator[None]:
    """Turn SIGTERM into `JobCancelled`, so that the job unwinds (rows written, lock freed)."""
    if threading.current_thread() is not threading.main_thread():
        yield  # signals reach the main thread only
        return

    def stop(_signum, _frame) -> None:
        raise JobCancelled("the job was cancelled")

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _end(league: LeagueHandle, job_id: str, status: str, message: str, **values) -> bool:
    """Give an active job its final status; False if it already had one (a cancel came first)."""
    with league.sessions.begin() as session:
        ended = repository.update_job(session=session, job_id=job_id, only_if=ACTIVE,
                                      status=status, message=_public(league, message),
                                      log_tail=_log_tail(league, job_id), **values)
    if ended:
        release_job(league.directory, job_id)
    return ended


def failure_message(error: BaseException) -> str:
    """Why a job failed, in one short line. An error that a Ray task raised is shown as that
    error: Ray's wrapper starts with the task's process, pid, node address and a traceback.
    Only the first line of any message is kept, since what follows is where it happened,
    not why; the full traceback is in the job's log."""
    ray_exceptions = sys.modules.get("ray.exceptions")  # loaded by whatever raised a Ray error
    while (ray_exceptions is not None and isinstance(error, ray_exceptions.RayTaskError)
           and error.cause is not None and error.cause is not error):
        error = error.cause
    if isinstance(error, ValidationError):
        reason = describe(error)
    else:
        lines = _TERMINAL_CODES.sub("", str(error)).strip().splitlines()
        reason = redact(lines[0], MAX_MESSAGE_CHARS) if lines else type(error).__name__
    # A refusal's message says all; any other error is named by its kind too.
    return reason if isinstance(error, LeagueError) else f"{type(error).__name__}: {reason}"


def _log_traceback(league: LeagueHandle, job_id: str) -> None:
    """Append the error being handled, with its traceback, to the job's log."""
    path = log_path(league, job_id)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a", encoding="utf-8", errors="backslashreplace") as log:
        log.write(traceback.format_exc())


def _public(league: LeagueHandle, text: str) -> str:
    """Text served by open GETs: no passwords, no server folders."""
    return redact(text).replace(str(league.config.root.resolve()), "<root>")


def _log_tail(league: LeagueHandle, job_id: str) -> str:
    """The last lines of the job's log (progress bars' redraws counted as lines), made public."""
    try:
        with open(log_path(league, job_id), "rb") as log:
            log.seek(max(0, log.seek(0, os.SEEK_END) - 16_384))
            text = log.read().decode("utf-8", "replace")
    except OSError:
        return ""
    lines = [line.rstrip() for line in re.split(r"[\r\n]+", text) if line.strip()]
    return _public(league, "\n".join(lines[-LOG_TAIL_LINES:]))


@contextmanager
def writing(league: LeagueHandle) -> Iterator[None]:
    """Be the league's one writer for a short block that is not a job (an import)."""
    _judge_active(league)
    with league_lock(league.directory):
        yield


# --- reading, judging and cancelling jobs ----------------------------------------------------


def get_job(league: LeagueHandle, job_id: str) -> Job:
    with league.sessions() as session:
        job = repository.get_job(session=session, job_id=job_id)
    if job is None or job.league_id != league.league_id:
        raise NotFound(f"league {league.name!r} has no job {job_id!r}")
    return _judged(league, job)


def list_jobs(league: LeagueHandle) -> list[Job]:
    """The league's jobs, newest first."""
    _judge_active(league)
    with league.sessions() as session:
        return repository.list_jobs(session=session, league_id=league.league_id)


def find_job(root: Path, job_id: str) -> tuple[LeagueHandle, Job]:
    """The job with this id in any league under `root`."""
    if not re.fullmatch(JOB_ID_PATTERN, job_id):
        raise NotFound(f"no job {job_id!r}")
    unreadable = []
    for name in list_leagues(root):
        try:
            league = open_league(root, name)
            with league.sessions() as session:
                job = repository.get_job(session=session, job_id=job_id)
        except NotFound:
            continue  # a league without rows yet cannot hold the job
        except LeagueError:
            unreadable.append(name)  # it may hold the job, but it cannot keep the others from it
            continue
        if job is not None and job.league_id == league.league_id:
            return league, _judged(league, job)
    if unreadable:
        raise NotFound(f"no job {job_id!r} in the leagues that can be read "
                       f"({', '.join(map(repr, unreadable))} cannot be read)")
    raise NotFound(f"no job {job_id!r}")


def _judge_active(league: LeagueHandle) -> None:
    with league.sessions() as session:
        active = repository.list_jobs(session=session, league_id=league.league_id,
                                      statuses=ACTIVE)
    for job in active:
        _judged(league, job)


def _judged(league: LeagueHandle, job: Job) -> Job:
    """The job as it is: an active job whose worker is gone is ended failed, with the reason."""
    if job.status in FINAL:
        return job
    death = _ray_death(job) if job.runner == "ray" else _process_death(job)
    if death is None:
        return job
    _end(league, job.id, "failed", death)  # unless it ended meanwhile: then that end stands
    with league.sessions() as session:
        return repository.get_job(session=session, job_id=job.id)


def _process_death(job: Job) -> str | None:
    if job.pid is None or job.host != socket.gethostname():
        return None  # not started yet, or on a host this process cannot see
    if Holder(job.pid, job.host).is_alive():
        return None
    return (f"its worker (pid {job.pid}) ended without reporting an end (killed?); "
            f"see {JOBS_DIR}/{job.id}.log")


def _ray_death(job: Job) -> str | None:
    if not os.environ.get(RAY_ADDRESS_ENV):
        return None  # the cluster is not known here: nothing to judge from
    from ray.job_submission import JobStatus

    try:
        client = _ray_client()
        info = client.get_job_info(RAY_ID_PREFIX + job.id)
    except Exception:  # an unreachable cluster says nothing about the job; judge it later
        return None
    if info.status in (JobStatus.PENDING, JobStatus.RUNNING):
        return None
    # It ended. Had the worker ended the row, the row would not be active any more.
    reason = " ".join((info.message or "").split())[:500]
    return f"its Ray job {RAY_ID_PREFIX}{job.id} is {info.status.value} ({reason})"


def cancel_job(league: LeagueHandle, job_id: str) -> Job:
    """Stop an active job: its row ends cancelled, its worker is stopped (SIGTERM, then SIGKILL
    for a local one; Ray's stop for a Ray job) and the league's lock is released. Completed
    work is kept, so the league resumes from its last snapshot. Cancelling a cancelled job is
    a no-op; a job that ended otherwise is a Conflict."""
    job = get_job(league, job_id)
    if job.status == "cancelled":
        return job
    if job.runner == "ray" and job.status in ACTIVE and not os.environ.get(RAY_ADDRESS_ENV):
        raise LeagueError(f"job {job_id} runs on a Ray cluster: cancel it where {RAY_ADDRESS_ENV} "
                          f"names that cluster")
    if job.status in FINAL or not _end(league, job_id, "cancelled", "cancelled"):
        raise Conflict(f"job {job_id} has already ended ({get_job(league, job_id).status})")
    if job.runner == "ray":
        _stop_ray_job(job)
    elif job.pid is not None and job.host == socket.gethostname():
        _stop_process(job.pid)
    release_job(league.directory, job_id)  # the worker's own release may not have run
    return get_job(league, job_id)


def _stop_process(pid: int) -> None:
    try:
        # A worker we started leads its own process group; anything else is signalled alone.
        group = os.getpgid(pid) == pid
        (os.killpg if group else os.kill)(pid, signal.SIGTERM)
        deadline = time.monotonic() + STOP_WAIT_S
        while Holder(pid, socket.gethostname()).is_alive() and time.monotonic() < deadline:
            time.sleep(0.1)
        if Holder(pid, socket.gethostname()).is_alive():
            (os.killpg if group else os.kill)(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass  # it ended meanwhile


def _stop_ray_job(job: Job) -> None:
    client = _ray_client()
    submission_id = RAY_ID_PREFIX + job.id
    client.stop_job(submission_id)  # SIGTERM, then SIGKILL after Ray's own grace period
    deadline = time.monotonic() + STOP_WAIT_S
    while time.monotonic() < deadline and not client.get_job_status(submission_id).is_terminal():
        time.sleep(0.2)
