"""`sac.eval_polyak`: a Polyak average of the learner's weights is evaluated and snapshotted,
while training acts and learns with the raw weights. (Its exact resume: test_algorithm.py.)"""

import math

import pytest
import torch
from pydantic import ValidationError

from arboids.training.algorithm import polyak_update
from arboids.training.config import SACSettings
from arboids.training.report import read_curve
from arboids.training.train import CSV_FIELDS, MetricsLog, evaluate_defender, train

from .test_algorithm import TINY, changed, engine, tiny, weights
from .test_train import CONFIG, rows, write


def averaging(polyak: float):
    return tiny(sac={**TINY["sac"], "eval_polyak": polyak}, evaluation={"episodes": 4})


def test_the_update_applies_the_formula_to_every_floating_point_tensor():
    generator = torch.Generator().manual_seed(0)
    average = {"w": torch.randn(4, 3, generator=generator), "b": torch.randn(3, generator=generator)}
    expected = {k: v.clone() for k, v in average.items()}
    for _ in range(5):
        current = {k: torch.randn(v.shape, generator=generator) for k, v in average.items()}
        polyak_update(average, current, 0.9)
        expected = {k: 0.9 * expected[k] + 0.1 * current[k] for k in expected}
    for key in expected:
        torch.testing.assert_close(average[key], expected[key])


@pytest.mark.parametrize("value", [1.0, -0.1])
def test_the_factor_lies_in_zero_to_one(value):
    with pytest.raises(ValidationError, match="eval_polyak"):
        SACSettings(eval_polyak=value)
    assert SACSettings(eval_polyak=0.99).eval_polyak == 0.99


def test_off_the_deployed_module_is_the_learners(ray_local):
    algo = engine(averaging(0.0))
    try:
        algo.train()
        assert algo.policy_module() is algo.learner_module()
        assert "success_rate_raw" not in evaluate_defender(algo, averaging(0.0))
    finally:
        algo.stop()


def test_on_the_deployed_module_averages_the_learners_weights_per_iteration(ray_local):
    cfg = averaging(0.5)
    algo = engine(cfg)
    try:
        assert algo.policy_module() is algo.learner_module()  # nothing to average yet
        expected = weights(algo.learner_module())
        for _ in range(3):
            algo.train()
            expected = {k: 0.5 * v + 0.5 * algo.learner_module().state_dict()[k]
                        for k, v in expected.items()}
        averaged = weights(algo.policy_module())
        assert algo.updates > 0 and changed(averaged, weights(algo.learner_module()))
        for key, value in expected.items():
            torch.testing.assert_close(averaged[key], value)
        # Training is unchanged: the env runner acts with the learner's raw weights.
        for key, value in algo.env_runner.module["defender"].state_dict().items():
            assert torch.equal(value, algo.learner_module().state_dict()[key]), key
        result = evaluate_defender(algo, cfg)
        assert 0 <= result["success_rate"] <= 1 and 0 <= result["success_rate_raw"] <= 1
    finally:
        algo.stop()


def test_train_logs_the_raw_weights_success_beside_the_averaged_ones(ray_local, tmp_path):
    config = {**CONFIG, "sac": {**CONFIG["sac"], "eval_polyak": 0.9}}
    logged = rows(train(write(tmp_path / "a.yaml", config), tmp_path / "run"))
    assert [int(r["env_steps"]) for r in logged] == [0, 500, 1000]
    assert logged[0]["success_rate_raw"] == logged[0]["success_rate"]  # nothing averaged yet
    assert all(0 <= float(r["success_rate_raw"]) <= 1 for r in logged)


def test_a_metrics_file_keeps_its_columns_and_the_report_reads_an_empty_raw_success(tmp_path):
    old = [field for field in CSV_FIELDS if field != "success_rate_raw"]
    (tmp_path / "metrics.csv").write_text(",".join(old) + "\n")  # a run from before the column
    row = {"env_steps": 0, "success_rate": 0.5, "mean_theta": 0.1, "agility_low": 1.5,
           "agility_high": 2.5, "success_rate_raw": 0.4}
    log = MetricsLog(tmp_path)
    log.write(row)
    log.close()
    (resumed,) = read_curve(tmp_path)
    assert list(resumed) == old and resumed["success_rate"] == 0.5

    fresh = tmp_path / "fresh"
    fresh.mkdir()
    for logged in (row, {key: value for key, value in row.items() if key != "success_rate_raw"}):
        log = MetricsLog(fresh)  # the second time as a resumed run, eval_polyak off
        log.write(logged)
        log.close()
    with_raw, without = read_curve(fresh)
    assert list(with_raw) == CSV_FIELDS and with_raw["success_rate_raw"] == 0.4
    assert math.isnan(without["success_rate_raw"])  # left empty
