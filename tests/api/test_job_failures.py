"""A failed job's message: the reason in one short line that names what failed, never the
server's paths, a pid, a node address or terminal colours; the traceback goes to its log."""

from __future__ import annotations

import json

import pytest
from arboids.league.domain.jobs import FillMatrix
from arboids.league.services import jobs
from arboids.league.services.players import UnloadableMember, controller
from arboids.policies.controllers import Member
from ray.exceptions import RayTaskError

RAY_TRACEBACK = ('Traceback (most recent call last):\n  File "/opt/site-packages/arboids/league/'
                 'evaluation.py", line 107, in _play_cell\n    raise error\n')


def _from_a_ray_task(cause: Exception) -> Exception:
    """`cause` as `ray.get` raises it when a task raised it: wrapped with the task's host."""
    return RayTaskError("_play_cell", RAY_TRACEBACK, cause, proctitle="\x1b[36mray::_play_cell()",
                        pid=4242, ip="10.1.2.3").as_instanceof_cause()


def test_a_corrupt_snapshot_is_named_without_its_path(tmp_path):
    snapshot = tmp_path / "snapshots" / "attacker-p1-1024"
    snapshot.mkdir(parents=True)
    (snapshot / "meta.json").write_text(json.dumps({"kind": "attacker_sac", "side": "attacker",
                                                    "model_config": {}}))
    (snapshot / "module.pt").write_bytes(b"\x0cnot a torch file")
    with pytest.raises(UnloadableMember) as caught:
        controller(Member("attacker-p1-1024", "attacker_sac", str(snapshot)), "attacker")
    assert str(caught.value).startswith("snapshot attacker-p1-1024 cannot be loaded: ")
    assert str(tmp_path) not in str(caught.value)


@pytest.mark.parametrize("cause, expected", [
    (UnloadableMember("snapshot attacker-p1-1024 cannot be loaded: invalid load key, '\\x0c'."),
     "snapshot attacker-p1-1024 cannot be loaded: invalid load key, '\\x0c'."),
    (ValueError("the env diverged\nFile \"/opt/x.py\", line 3"), "ValueError: the env diverged"),
])
def test_an_error_from_a_ray_task_is_shown_as_its_cause(cause, expected):
    assert jobs.failure_message(_from_a_ray_task(cause)) == expected


def test_a_failed_job_keeps_its_traceback_in_its_log_only(league, monkeypatch):
    cause = UnloadableMember("snapshot attacker-p1-1024 cannot be loaded: invalid load key")

    def fail(*_args):
        raise _from_a_ray_task(cause)

    monkeypatch.setattr(jobs, "_run", fail)
    job = jobs.create_job(league, FillMatrix())
    with pytest.raises(RayTaskError):
        jobs.run_job(league, job.id)
    ended = jobs.get_job(league, job.id)
    assert (ended.status, ended.message) == ("failed", str(cause))
    assert "Traceback" not in ended.log_tail
    log = jobs.log_path(league, job.id).read_text()
    assert "Traceback" in log and "pid=4242" in log
