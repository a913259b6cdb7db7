"""`arboids study`: the report's aggregation over seeds, one real Tune study and its resume, bad input."""

import csv
import json

import pytest
import yaml
from typer.testing import CliRunner

from arboids.cli import app
from arboids.training.config import TrainConfig
from arboids.training.report import compare_studies, join_resumes, report_study
from arboids.training.study import plan_study, prepare_out

# The smallest study run: two evaluations after step 0, a few seconds of training each.
CONFIG = {"name": "tiny", "total_steps": 300, "model": {"hidden": 16},
          "sac": {"batch_size": 16, "warmup_steps": 40, "buffer_size": 5000},
          "evaluation": {"every_steps": 150, "episodes": 4}, "checkpoint_every_steps": 300,
          "runners": {"envs_per_runner": 8, "steps_per_iteration": 150}}

# Fake evaluations of 10 episodes: (env steps between evaluations, seconds between evaluations,
# success per evaluation, (captures, time-outs) at the final evaluation), per kind and seed.
FAKE = {
    "arboids": [(100, 60, [0.1, 0.5, 0.8, 0.9, 0.7, 0.8, 0.9], (6, 3)),
                (100, 60, [0.0, 0.2, 0.4, 0.6, 0.85, 0.9, 1.0], (10, 0)),
                (100, 60, [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6], (3, 3))],
    "sac": [(100, 30, [0.8, 0.9, 0.9, 1.0], (0, 10)),
            (100, 30, [0.2, 0.8, 0.6, 0.9], (9, 0)),
            (100, 30, [0.1, 0.3, 0.85, 0.7], (4, 3))],
}


def write_metrics(run_dir, rows):
    run_dir.mkdir(parents=True)
    with open(run_dir / "metrics.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, ["env_steps", "wall_s", "success_rate", "capture", "timeout"])
        writer.writeheader()
        writer.writerows(rows)


def fake_rows(step, seconds, successes, final):
    rows = [{"env_steps": step * i, "wall_s": seconds * i, "success_rate": s,
             "capture": round(10 * s), "timeout": 0} for i, s in enumerate(successes)]
    rows[-1].update(capture=final[0], timeout=final[1])
    return rows


def fake_study(path, config=CONFIG, kinds=("arboids", "sac")):
    out = prepare_out(path, plan_study(TrainConfig(**config), list(kinds), 3, None))
    for kind in kinds:
        for seed, fake in enumerate(FAKE[kind]):
            write_metrics(out / "runs" / f"{kind}-s{seed}", fake_rows(*fake))
    return out


def spread(median, low, high, n=3):
    return {"median": pytest.approx(median), "min": pytest.approx(low), "max": pytest.approx(high), "n": n}


def test_report_aggregates_seeds_per_kind(tmp_path):
    out = fake_study(tmp_path / "study")
    table = report_study(out)
    summary = json.loads((out / "study.json").read_text())["summary"]

    # arboids: seed 2 never reaches 0.8; trapezoid means 4.2/6, 3.45/6 and 1.8/6.
    assert summary["arboids"] == {
        "seeds": 3,
        "peak": spread(0.9, 0.6, 1.0),
        "first_steps": spread(300, 200, 400, n=2),
        "first_min": spread(3, 2, 4, n=2),
        "lowest": spread(0.0, 0.0, 0.1),
        "last_third": spread(0.8, 0.5, 2.75 / 3),  # the evaluations at 400, 500 and 600 steps
        "last_third_jump": spread(0.1, 0.1, 0.1),
        "mean": spread(0.575, 0.3, 0.7),
        "capture_share": spread(2 / 3, 0.5, 1.0),
        "timeout_share": spread(1 / 3, 0.0, 0.5),
    }
    # sac: all reach 0.8 (seed 0 at its first evaluation); last third = the steps 200 and 300.
    assert summary["sac"] == {
        "seeds": 3,
        "peak": spread(0.9, 0.85, 1.0),
        "first_steps": spread(100, 0, 200),
        "first_min": spread(0.5, 0, 1),
        "lowest": spread(0.2, 0.1, 0.8),
        "last_third": spread(0.775, 0.75, 0.95),
        "last_third_jump": spread(0.15, 0.1, 0.3),
        "mean": spread(0.65, 1.55 / 3, 0.9),
        "capture_share": spread(4 / 7, 0.0, 1.0),
        "timeout_share": spread(3 / 7, 0.0, 1.0),
    }
    assert "| arboids | 3 | 0.900 [0.600, 1.000] | 300 [200, 400]; never: 1 |" in table
    assert (out / "summary.md").read_text().strip() == table
    assert (out / "curves.png").stat().st_size > 0


def test_a_resumed_curve_keeps_the_latest_row_per_step_and_counts_time_across_restarts():
    # Killed after the evaluation at 300, resumed from the checkpoint at 200: the clock restarts.
    rows = [{"env_steps": step, "wall_s": wall, "success_rate": 0.0}
            for step, wall in ((0, 10), (100, 70), (200, 130), (300, 190), (300, 50), (400, 110))]
    joined = join_resumes(rows)
    assert [(r["env_steps"], r["wall_s"]) for r in joined] == [(0, 10), (100, 70), (200, 130),
                                                               (300, 240), (400, 300)]


def test_a_study_directory_takes_new_steps_and_grids_but_not_another_config(tmp_path):
    base = TrainConfig(**CONFIG)
    prepare_out(tmp_path, plan_study(base, ["sac"], 1, None))
    prepare_out(tmp_path, plan_study(base, ["sac", "rp"], 2, 600))  # train further, more runs
    other = TrainConfig(**{**CONFIG, "model": {"hidden": 32}})
    with pytest.raises(ValueError, match="holds a study of another config"):
        prepare_out(tmp_path, plan_study(other, ["sac"], 1, None))


def test_a_study_refuses_several_learners_per_trial():
    base = TrainConfig(**{**CONFIG, "runners": {**CONFIG["runners"], "learners": 2}})
    with pytest.raises(ValueError, match=r"runners\.learners: 1"):
        plan_study(base, ["sac"], 1, None)


def metrics(run_dir):
    with open(run_dir / "metrics.csv") as f:
        return list(csv.DictReader(f))


def test_study_runs_the_grid_on_tune_and_a_rerun_trains_nothing_again(ray_local, tmp_path):
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(CONFIG))
    out = tmp_path / "study"
    args = ["study", str(config), "--seeds", "2", "--defenders", "sac", "--out", str(out)]

    first = CliRunner().invoke(app, args)
    assert first.exit_code == 0, first.output
    runs = [out / "runs" / f"sac-s{seed}" for seed in (0, 1)]
    before = [metrics(run) for run in runs]
    assert all(len(rows) >= 2 and int(rows[-1]["env_steps"]) >= 300 for rows in before)
    assert all(yaml.safe_load((run / "trial.yaml").read_text())["seed"] == seed
               for seed, run in enumerate(runs))
    study = json.loads((out / "study.json").read_text())
    assert study["summary"]["sac"]["seeds"] == 2 and "| sac | 2 |" in first.output
    assert (out / "summary.md").is_file() and (out / "curves.png").stat().st_size > 0

    again = CliRunner().invoke(app, args)
    assert again.exit_code == 0, again.output
    assert [metrics(run) for run in runs] == before


@pytest.mark.parametrize("args, fragment", [
    (["--defenders", "arboids,boids"], "--defenders must be a comma-separated list"),
    (["--defenders", "sac,sac"], "names a kind twice"),
    (["--seeds", "0"], "--seeds must be between 1 and 32"),
    (["--seeds", "33"], "--seeds must be between 1 and 32"),
    (["--steps", "0"], "--steps"),
    (["--out", "{file}"], "is not a directory"),
    (["--out", "{full}"], "non-empty directory"),
])
def test_bad_input_is_one_line_and_a_non_zero_exit(tmp_path, args, fragment):
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(CONFIG))
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "notes.txt").write_text("mine")
    args = [arg.format(file=config, full=tmp_path / "full") for arg in args]
    result = CliRunner().invoke(app, ["study", str(config), *args], env={"COLUMNS": "300"})
    assert result.exit_code != 0, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exc_info
    assert "Traceback" not in result.output and fragment in result.output, result.output


def test_a_missing_or_bad_config_is_refused(tmp_path):
    missing = CliRunner().invoke(app, ["study", str(tmp_path / "nope.yaml")], env={"COLUMNS": "300"})
    assert missing.exit_code != 0 and "does not exist" in missing.output
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"sac": {"gamma": 7}}))
    refused = CliRunner().invoke(app, ["study", str(bad)])
    assert refused.exit_code == 2 and "sac.gamma" in refused.output and "Traceback" not in refused.output


def test_studies_compare_in_one_table_and_plot_when_they_share_their_evaluation(tmp_path):
    plain = fake_study(tmp_path / "plain", kinds=("arboids",))
    shaped = fake_study(tmp_path / "shaped", {**CONFIG, "env": {"formation_reward": False}})
    table = compare_studies([plain, shaped], tmp_path / "both.png")
    assert "| plain/arboids | 3 | 0.900 [0.600, 1.000] |" in table
    assert "| shaped/arboids | 3 | 0.900 [0.600, 1.000] |" in table
    assert "| shaped/sac | 3 | 0.900 [0.850, 1.000] |" in table
    assert (tmp_path / "both.png").stat().st_size > 0
    assert not (plain / "summary.md").exists()  # nothing written into the studies

    other = fake_study(tmp_path / "other", {**CONFIG, "evaluation": {"every_steps": 150, "episodes": 8}})
    with pytest.raises(ValueError, match="other episodes"):
        compare_studies([plain, other])
    with pytest.raises(ValueError, match="different names"):
        compare_studies([plain, plain])
