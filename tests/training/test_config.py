"""One schema validates both shipped configs and names what is wrong in a bad one."""

from pathlib import Path

import pytest
import yaml
from pydantic import ValidationError

from arboids.training.config import TrainConfig, load_config

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


@pytest.mark.parametrize("name", ["paper.yaml", "quick.yaml"])
def test_shipped_configs_validate(name):
    cfg = load_config(CONFIGS / name)
    assert cfg.defender == "arboids" and cfg.opponents == {"apf": 1.0}


def test_paper_config_has_the_paper_settings():
    cfg = load_config(CONFIGS / "paper.yaml")
    assert (cfg.sac.actor_lr, cfg.sac.critic_lr, cfg.sac.batch_size, cfg.sac.gamma, cfg.sac.tau) == (
        1e-4, 1e-4, 4096, 0.99, 0.005)
    assert (cfg.total_steps, cfg.sac.warmup_steps, cfg.evaluation.every_steps) == (1_000_000, 50_000, 5000)
    assert cfg.model.hidden == 512 and cfg.env.n_defenders == 3
    assert cfg.agility_range(0) == (1.5, 2.5) and cfg.agility_range(999_999) == (2.25, 3.25)


@pytest.mark.parametrize("data, field", [
    ({"sac": {"batch_sise": 256}}, "sac.batch_sise"),
    ({"env": {"n_defenders": 0}}, "env.n_defenders"),
    ({"defender": "robot"}, "defender"),
    ({"curriculum": {"start": 0.4, "half_width": 0.5}}, "curriculum"),
    ({"warp": 9}, "warp"),
])
def test_bad_configs_name_the_field(data, field, tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ValidationError, match=field.replace(".", r"\.")):
        load_config(path)


def test_curriculum_off_uses_the_env_agility():
    cfg = TrainConfig.model_validate({"curriculum": {"enabled": False}, "env": {"agility": 2.0}})
    assert cfg.agility_range(0) == cfg.agility_range(10**6) == (2.0, 2.0)


def test_compile_asks_for_one_learner():
    """The compiled step takes Adam's step inside its graph; several learners (which average
    gradients before Adam) are refused, by name."""
    assert TrainConfig.model_validate({"runners": {"compile": True}}).runners.compile
    with pytest.raises(ValidationError, match=r"runners\.compile: false or runners\.learners: 1"):
        TrainConfig.model_validate({"runners": {"compile": True, "learners": 2}})


def test_update_threads_is_refused_with_what_to_do():
    """The two-thread update is gone: a config that still sets it is told to delete the line."""
    with pytest.raises(ValidationError) as error:
        TrainConfig.model_validate({"runners": {"update_threads": 1}})
    (only,) = error.value.errors(include_url=False)
    assert only["loc"] == ("runners",)
    assert "update_threads is no longer a setting" in only["msg"]
    assert "delete it; runners.compile: true is the fast path" in only["msg"]


def test_several_learners_ask_for_a_batch_they_split_evenly():
    ok = TrainConfig.model_validate({"sac": {"batch_size": 256}, "runners": {"learners": 2}})
    assert ok.runners.learners == 2
    with pytest.raises(ValidationError, match=r"sac\.batch_size \(255\) must split evenly"):
        TrainConfig.model_validate({"sac": {"batch_size": 255}, "runners": {"learners": 2}})
