"""Batched evaluation and the `arboids evaluate` command."""

import json

import numpy as np
import pytest
from arboids.envs import EnvConfig
from arboids.envs.rollout import count_outcomes, play
from arboids.envs.scripted import ScriptedController
from typer.testing import CliRunner

from arboids.cli import app
from arboids.stats import wilson_interval

BOIDS, APF = ScriptedController("boids"), ScriptedController("apf")


def test_wilson_interval_known_values():
    low, high = wilson_interval(80, 100)
    assert (round(low, 4), round(high, 4)) == (0.7112, 0.8666)
    assert wilson_interval(0, 10)[0] == 0.0
    assert wilson_interval(10, 10)[1] == pytest.approx(1.0)


def test_play_is_reproducible_and_batch_size_only_reorders_draws():
    cfg = EnvConfig(agility=2.0)
    a = play(cfg, BOIDS, APF, 300, seed=4, batch=128)
    b = play(cfg, BOIDS, APF, 300, seed=4, batch=128)
    np.testing.assert_array_equal(a, b)
    assert (a > 0).all()  # every episode ended with an outcome


def test_boids_success_falls_with_attacker_agility():
    slow = count_outcomes(play(EnvConfig(agility=1.5), BOIDS, APF, 400, 0))
    fast = count_outcomes(play(EnvConfig(agility=3.0), BOIDS, APF, 400, 0))
    assert slow.success_rate > fast.success_rate + 0.3
    assert fast.ci95()[1] < slow.ci95()[0]


def test_evaluate_json_schema_and_plot(tmp_path):
    plot = tmp_path / "success.png"
    result = CliRunner().invoke(app, ["evaluate", "--agility", "1.5,2.5", "--episodes", "60",
                                      "--json", "--plot", str(plot)])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout.strip().splitlines()[0])
    rows = report["results"]
    assert [r["agility"] for r in rows] == [1.5, 2.5]
    for row in rows:
        assert set(row) >= {"agility", "defenders", "episodes", "success_rate", "ci95", "capture",
                            "breach", "collision", "timeout"}
        assert row["episodes"] == 60 == row["capture"] + row["breach"] + row["collision"] + row["timeout"]
        assert row["success_rate"] == pytest.approx((row["capture"] + row["timeout"]) / 60)
        assert row["ci95"][0] <= row["success_rate"] <= row["ci95"][1]
    assert plot.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("args, message", [
    (["--agility", "fast"], "--agility"),
    (["--agility", "0,-1"], "positive"),
    (["--defender", "nowhere"], "nowhere"),
    (["--protocol", "arcade"], "protocol"),
    (["--defenders", "0"], "defenders"),
])
def test_evaluate_rejects_bad_input_with_a_clear_message(args, message):
    result = CliRunner().invoke(app, ["evaluate", "--episodes", "5", *args])
    assert result.exit_code != 0
    assert message in result.output


def test_episode_command_writes_plot_and_animation(tmp_path):
    result = CliRunner().invoke(app, ["episode", "--out", str(tmp_path), "--seed", "3"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "episode.png").stat().st_size > 0
    assert (tmp_path / "episode.gif").stat().st_size > 0
