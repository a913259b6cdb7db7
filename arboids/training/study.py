"""`arboids study CONFIG`: a grid of training runs (defender kind x seed) on Ray Tune.

    OUT/study.json          the grid: the base config, the kinds, the seeds, the runs (and,
                            once reported, the summary of `report.report_study`)
    OUT/runs/<kind>-s<seed>/  one `train.train()` run directory per trial, with its trial.yaml
    OUT/tune/               Tune's own bookkeeping
    OUT/curves.png, OUT/summary.md   the report

Each Tune trial asks for one CPU and is exactly one `train()` run on a derived config: the base
config with `defender` and `seed` (and `total_steps`, when the study sets it) overridden. Tune
runs as many at once as the Ray cluster's CPUs allow. Running the same study again resumes it:
an unfinished run continues from its latest checkpoint (train()'s resume), and a run whose
train() call returned on the same derived config is not trained again.
"""

from __future__ import annotations

import json
import os
import typing
from pathlib import Path

import yaml
from ray import tune
from tqdm import tqdm

from ..ray_connect import connect_ray
from .config import TrainConfig, TrainingSettings
from .report import STUDY_FILE, join_resumes, read_curve, seed_summary
from .train import train

DEFENDERS: tuple[str, ...] = typing.get_args(TrainingSettings.model_fields["defender"].annotation)
MAX_SEEDS = 32
RUNS_DIR = "runs"
TRIAL_CONFIG = "trial.yaml"
# Written when train() returns: the derived config it finished, so a rerun skips the run (a run
# bounded by time_limit_minutes would otherwise train for another time limit).
FINISHED = "finished.json"


def parse_defenders(text: str) -> list[str]:
    """'arboids,rp,sac' as a list of distinct trainable defender kinds."""
    kinds = [part.strip() for part in text.split(",") if part.strip()]
    unknown = [kind for kind in kinds if kind not in DEFENDERS]
    if not kinds or unknown:
        raise ValueError(f"--defenders must be a comma-separated list of {', '.join(DEFENDERS)}; "
                         f"got {text!r}")
    if len(set(kinds)) < len(kinds):
        raise ValueError(f"--defenders names a kind twice: {text!r}")
    return kinds


def run_name(defender: str, seed: int) -> str:
    return f"{defender}-s{seed}"


def trial_config(base: dict, defender: str, seed: int) -> dict:
    """The config one trial trains: the study's base config for this kind and seed. Vanilla
    SAC has no Boids prior, so a base config's prior start (`prior`) does not apply to it."""
    config = {**base, "name": run_name(defender, seed), "defender": defender, "seed": seed}
    if defender == "sac":
        config.pop("prior", None)
    return config


def plan_study(base: TrainConfig, defenders: list[str], seeds: int, steps: int | None) -> dict:
    """The study.json grid: kinds x seeds 0 ... seeds-1, each derived config validated here."""
    if not 1 <= seeds <= MAX_SEEDS:
        raise ValueError(f"--seeds must be between 1 and {MAX_SEEDS}, got {seeds}")
    config = base.model_dump(mode="json")
    if steps is not None:
        config["total_steps"] = steps
    if TrainConfig.model_validate(config).runners.learners > 1:
        # Each trial runs its learner in the trial's process; several learners would be Ray
        # actors outside the CPUs Tune reserved for it. A study's trials use the cores anyway.
        raise ValueError("a study runs its trials side by side on the cores: set "
                         "runners.learners: 1 (one learner in each trial's process)")
    runs = {}
    for defender in defenders:
        for seed in range(seeds):
            TrainConfig.model_validate(trial_config(config, defender, seed))
            name = run_name(defender, seed)
            runs[name] = {"defender": defender, "seed": seed, "dir": f"{RUNS_DIR}/{name}"}
    return {"config": config, "defenders": defenders, "seeds": list(range(seeds)), "runs": runs}


def prepare_out(out: Path, plan: dict) -> Path:
    """Create (or reopen) the study directory and write its study.json; returns it absolute.

    A non-empty directory that holds no study is refused, and so is a study of another base
    config: its unfinished runs would resume under different settings. Only total_steps may
    change between invocations (to train further), and the grid may grow or shrink.
    """
    out = Path(out).expanduser().resolve()  # Tune's storage path must be absolute
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a directory")
    study_file = out / STUDY_FILE
    if study_file.is_file():
        previous = json.loads(study_file.read_text())["config"]
        if not _same_but_steps(previous, plan["config"]):
            raise ValueError(f"--out {out} holds a study of another config; give another --out")
    elif out.is_dir() and any(out.iterdir()):
        raise ValueError(f"--out {out} is a non-empty directory without a {STUDY_FILE}")
    out.mkdir(parents=True, exist_ok=True)
    study_file.write_text(json.dumps(plan, indent=2) + "\n")
    return out


def _same_but_steps(a: dict, b: dict) -> bool:
    """Whether two configs differ at most in total_steps (compared validated, defaults filled in)."""
    return (TrainConfig.model_validate({**a, "total_steps": 1})
            == TrainConfig.model_validate({**b, "total_steps": 1}))


def run_trial(params: dict, base: dict, runs_dir: str) -> None:
    """The Tune trainable: one train() run for params' defender and seed, then its summary."""
    name = run_name(params["defender"], params["seed"])
    config = trial_config(base, params["defender"], params["seed"])
    run_dir = Path(runs_dir) / name
    run_dir.mkdir(parents=True, exist_ok=True)
    finished = run_dir / FINISHED
    if not (finished.is_file() and json.loads(finished.read_text()) == config):
        (run_dir / TRIAL_CONFIG).write_text(yaml.safe_dump(config, sort_keys=False))
        train(run_dir / TRIAL_CONFIG, run_dir)
        finished.write_text(json.dumps(config, indent=2) + "\n")
    summary = seed_summary(join_resumes(read_curve(run_dir)))
    tune.report({key: value for key, value in summary.items() if value is not None})


class _FinishedRuns(tune.Callback):
    """A progress bar over finished trials, in place of Tune's status tables."""

    def __init__(self, total: int):
        self.total, self.bar = total, None

    def setup(self, **info) -> None:
        # Made here, not in __init__: Tune pickles its callbacks, and a tqdm bar cannot be.
        self.bar = tqdm(total=self.total, unit="run", desc="study")

    def on_trial_complete(self, iteration, trials, trial, **info) -> None:
        self.bar.update()
        self.bar.set_postfix_str(f"{trial} done")

    def on_trial_error(self, iteration, trials, trial, **info) -> None:
        self.bar.update()
        self.bar.set_postfix_str(f"{trial} failed")

    def on_experiment_end(self, trials, **info) -> None:
        self.bar.close()


def _trial_name(trial) -> str:
    return run_name(trial.config["defender"], trial.config["seed"])


def run_study(out: Path, plan: dict, concurrent: int | None = None) -> list[str]:
    """Run the plan's trials on Tune (at most `concurrent` at once); returns one line per failure."""
    # log_to_driver off: each trial's own progress bar would interleave with the study's.
    connect_ray(num_cpus=os.cpu_count(), log_to_driver=False)
    # A trial reserves the one CPU its updates run on, so that Tune does not crowd the cores.
    trainable = tune.with_resources(
        tune.with_parameters(run_trial, base=plan["config"], runs_dir=str(out / RUNS_DIR)), {"cpu": 1})
    tuner = tune.Tuner(
        trainable,
        param_space={"defender": tune.grid_search(plan["defenders"]),
                     "seed": tune.grid_search(plan["seeds"])},
        tune_config=tune.TuneConfig(max_concurrent_trials=concurrent, trial_name_creator=_trial_name),
        run_config=tune.RunConfig(name="tune", storage_path=str(out), verbose=0,
                                  callbacks=[_FinishedRuns(len(plan["runs"]))]),
    )
    results = tuner.fit()
    return [f"run {run_name(r.config['defender'], r.config['seed'])} failed; its traceback is in "
            f"{r.path}/error.txt" for r in results if r.error]

