"""One writer per league: concurrent writers, stale locks, hand-over to a job, CLI refusals."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time

import pytest
import yaml
from arboids.league.cli import EXIT_BUSY, app
from arboids.league.lock import LOCK_FILE, LeagueLocked, hand_over, league_lock, release_job
from arboids.league.services import leagues
from typer.testing import CliRunner

# Waits for `go` to appear, then tries the lock once (for a job, if named); holds it `hold_s`.
WRITER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from arboids.league.lock import LeagueLocked, league_lock
    directory, go, hold_s = Path(sys.argv[1]), Path(sys.argv[2]), float(sys.argv[3])
    job = sys.argv[4] if len(sys.argv) > 4 else None
    print("ready", flush=True)
    while not go.exists():
        time.sleep(0.01)
    try:
        with league_lock(directory, job=job):
            print("held", flush=True)
            time.sleep(hold_s)
    except LeagueLocked as error:
        print("refused:", error, flush=True)
""")


def _writer(directory, go, hold_s=0.0, job=None) -> subprocess.Popen:
    process = subprocess.Popen([sys.executable, "-c", WRITER, str(directory), str(go), str(hold_s),
                                *([job] if job else [])], stdout=subprocess.PIPE, text=True)
    assert process.stdout.readline().strip() == "ready"
    return process


def _output(process: subprocess.Popen) -> str:
    """The rest of what the writer printed, once it ended (read through the same buffer as
    `ready` was: `communicate` would skip what that buffer already holds)."""
    output = process.stdout.read().strip()
    process.wait(60)
    return output


@pytest.mark.slow  # starts a process
def test_of_two_concurrent_writer_processes_exactly_one_proceeds(tmp_path):
    go = tmp_path / "go"
    writers = [_writer(tmp_path, go, hold_s=3.0) for _ in range(2)]
    go.touch()
    outputs = [_output(w) for w in writers]
    held = [w for w, output in zip(writers, outputs) if output == "held"]
    refused = [output for output in outputs if output.startswith("refused:")]
    assert len(held) == 1 and len(refused) == 1, outputs
    assert "another process is writing league" in refused[0]
    assert str(held[0].pid) not in refused[0] and socket.gethostname() not in refused[0]
    with league_lock(tmp_path):  # released by the one that held it
        pass


def test_two_threads_of_one_process_are_two_writers(tmp_path):
    held, release = threading.Event(), threading.Event()

    def hold() -> None:
        with league_lock(tmp_path):
            held.set()
            release.wait(10)

    thread = threading.Thread(target=hold)
    thread.start()
    held.wait(10)
    try:
        with pytest.raises(LeagueLocked, match="another request is writing league"):
            with league_lock(tmp_path):
                pass
    finally:
        release.set()
        thread.join()


@pytest.mark.slow  # starts a process
def test_a_killed_holder_does_not_block_the_next_writer(tmp_path):
    holder = _writer(tmp_path, tmp_path / "go", hold_s=60.0)
    (tmp_path / "go").touch()
    assert holder.stdout.readline().strip() == "held"
    with pytest.raises(LeagueLocked):
        with league_lock(tmp_path):
            pass
    holder.send_signal(signal.SIGKILL)
    holder.wait(10)
    with league_lock(tmp_path):
        assert (tmp_path / LOCK_FILE).read_text().split()[0] == str(os.getpid())
    assert (tmp_path / LOCK_FILE).read_text() == ""  # emptied on release


@pytest.mark.slow  # starts a process
def test_a_record_naming_a_dead_pid_of_this_host_is_stale(tmp_path):
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    (tmp_path / LOCK_FILE).write_text(f"{gone.pid} {socket.gethostname()}\n")
    with league_lock(tmp_path):
        pass


def test_a_record_of_another_host_is_never_taken_over(tmp_path):
    (tmp_path / LOCK_FILE).write_text("4242 some-other-host\n")
    with pytest.raises(LeagueLocked, match=f"another process .*delete {LOCK_FILE}") as refused:
        with league_lock(tmp_path):
            pass
    assert "4242" not in str(refused.value) and "some-other-host" not in str(refused.value)


@pytest.mark.slow  # starts a process
def test_a_lock_handed_to_a_job_is_taken_by_that_job_only(tmp_path):
    go = tmp_path / "go"
    go.touch()
    with league_lock(tmp_path):
        hand_over(tmp_path, "job-a")
    # Queued: nobody writes yet, but the league stays the job's, even for the process that queued it.
    assert "(job job-a)" in _output(_writer(tmp_path, go))
    assert "(job job-a)" in _output(_writer(tmp_path, go, job="job-b"))
    with pytest.raises(LeagueLocked, match="job job-a"):
        with league_lock(tmp_path):
            pass
    assert _output(_writer(tmp_path, go, job="job-a")) == "held"
    with league_lock(tmp_path):  # the job's worker released it when it ended
        pass


@pytest.mark.slow  # starts a process
def test_a_lock_handed_to_a_process_is_taken_over_by_its_job(tmp_path):
    go = tmp_path / "go"
    worker = _writer(tmp_path, go, hold_s=1.0, job="job-a")
    with league_lock(tmp_path):
        hand_over(tmp_path, "job-a")
        hand_over(tmp_path, "job-a", pid=worker.pid)  # once its worker is started
    assert (tmp_path / LOCK_FILE).read_text().split() == [str(worker.pid), socket.gethostname(),
                                                          "job-a"]
    go.touch()
    assert _output(worker) == "held"
    assert (tmp_path / LOCK_FILE).read_text() == ""


def test_the_record_of_a_job_ended_elsewhere_is_released_by_its_id(tmp_path):
    (tmp_path / LOCK_FILE).write_text("4242 some-other-host job-a\n")
    release_job(tmp_path, "job-b")
    with pytest.raises(LeagueLocked, match="job job-a"):
        with league_lock(tmp_path):
            pass
    release_job(tmp_path, "job-a")
    with league_lock(tmp_path):
        pass


@pytest.fixture
def root(tmp_path):
    config = tmp_path / "alpha.yaml"
    config.write_text(yaml.safe_dump({"name": "alpha", "root": str(tmp_path / "leagues"),
                                      "phases": [{"side": "defender", "env_steps": 10}]}))
    assert CliRunner().invoke(app, ["init", str(config)]).exit_code == 0
    yield tmp_path / "leagues"
    leagues.close_databases()


@pytest.mark.slow  # starts a process
@pytest.mark.parametrize("command", [
    ["resume"],
    ["matrix", "--fill"],
    ["evaluate", "boids"],
    ["exploit", "boids", "--steps", "10"],
    ["import", "somewhere", "--name", "mine"],
])
def test_a_second_writer_command_exits_busy_with_the_holder_named(root, command):
    holder = _writer(root / "alpha", root / "go", hold_s=60.0)
    (root / "go").touch()
    assert holder.stdout.readline().strip() == "held"
    try:
        result = CliRunner().invoke(app, [*command, "--root", str(root)])
    finally:
        holder.kill()
        holder.wait()
    assert result.exit_code == EXIT_BUSY, result.output
    assert "another process is writing league 'alpha'" in result.output
    assert str(holder.pid) not in result.output
    assert "Traceback" not in result.output


@pytest.mark.slow  # starts a process
def test_a_league_is_not_created_while_another_process_writes_it(root):
    holder = _writer(root / "alpha", root / "go", hold_s=60.0)
    (root / "go").touch()
    assert holder.stdout.readline().strip() == "held"
    try:
        with pytest.raises(LeagueLocked):
            leagues.create_league(leagues.open_league(root, "alpha").config)
    finally:
        holder.kill()
        holder.wait()
    leagues.create_league(leagues.open_league(root, "alpha").config)  # free once it is gone


@pytest.mark.slow  # starts a process
def test_a_killed_holder_not_yet_reaped_does_not_block(tmp_path):
    holder = _writer(tmp_path, tmp_path / "go", hold_s=60.0)
    (tmp_path / "go").touch()
    assert holder.stdout.readline().strip() == "held"
    holder.send_signal(signal.SIGKILL)
    while open(f"/proc/{holder.pid}/stat").read().rpartition(")")[2].split()[0] != "Z":
        time.sleep(0.01)  # a zombie until waited for, as a job is until the API's watcher reaps it
    try:
        with league_lock(tmp_path):
            pass
    finally:
        holder.wait()
