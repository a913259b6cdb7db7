"""League configs: the shipped ones load; unknown keys and bad values name the field."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from arboids.league.config import InitConfig, LeagueConfig, load_league_config
from pydantic import ValidationError

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
BASE = {"name": "alpha", "phases": [{"side": "defender", "env_steps": 100}]}


def _error_locations(data: dict) -> list[str]:
    with pytest.raises(ValidationError) as caught:
        LeagueConfig.model_validate(data)
    return [".".join(map(str, e["loc"])) for e in caught.value.errors()]


def test_the_paper_league_has_five_alternating_phases_of_2_5m_steps():
    config = load_league_config(CONFIGS / "league-paper.yaml")
    assert [p.side for p in config.phases] == ["defender", "attacker"] * 2 + ["defender"]
    assert config.total_env_steps == 2_500_000


def test_the_quick_league_is_small_and_its_training_section_validates():
    config = load_league_config(CONFIGS / "league-quick.yaml")
    assert config.total_env_steps <= 20_000
    sides = [phase.side for phase in config.phases]
    assert sides[0] == "defender" and all(a != b for a, b in zip(sides, sides[1:]))
    assert config.training.model.hidden == 128  # the shipped ARBoids it starts from
    assert (InitConfig.path_of(config.init.defender) / "module.pt").is_file()
    assert config.learner_steps("defender") == sum(p.env_steps for p in config.phases if p.side == "defender")


def test_the_day_league_is_the_papers_alternation_from_a_trained_start():
    config = load_league_config(CONFIGS / "league-day.yaml")
    assert [p.side for p in config.phases] == ["defender", "attacker"] * 2 + ["defender"]
    assert config.total_env_steps <= 500_000  # sized for under 2 hours on the 2-core box
    assert config.init.defender is not None and config.training.model.a_drl == "residual"


def test_a_defender_sampling_overrides_sampling_for_the_defender_only():
    config = LeagueConfig.model_validate({**BASE, "defender_sampling": {
        "mode": "mixture", "scripted_weight": 0.3}})
    assert config.sampling_for("defender").mode == "mixture"
    assert config.sampling_for("attacker").mode == "pfsp"
    assert config.sampling_for("defender").scripted_weight == 0.3
    assert LeagueConfig.model_validate(BASE).sampling_for("defender").mode == "pfsp"


def test_attacker_sac_changes_the_attackers_training_only():
    config = LeagueConfig.model_validate({**BASE, "training": {"sac": {"initial_alpha": 0.01}},
                                          "attacker_sac": {"initial_alpha": 1.0,
                                                           "warmup_actions": "uniform"}})
    attacker, defender = config.training_for("attacker").sac, config.training_for("defender").sac
    assert (attacker.initial_alpha, attacker.warmup_actions) == (1.0, "uniform")
    assert (defender.initial_alpha, defender.warmup_actions) == (0.01, "uniform")
    assert attacker.batch_size == defender.batch_size  # the rest is `training.sac`'s
    plain = LeagueConfig.model_validate(BASE)
    assert plain.training_for("attacker") == plain.training_for("defender") == plain.training


@pytest.mark.parametrize("change, message", [
    ({"nonsense": 1}, "attacker_sac: nonsense: Extra inputs"),
    ({"initial_alpha": -1.0}, "attacker_sac: initial_alpha: Input should be greater than 0"),
    ({"warmup_steps": 1.5}, "attacker_sac: warmup_steps: Input should be a valid integer"),
])
def test_a_bad_attacker_sac_value_is_refused_at_load(change, message):
    with pytest.raises(ValidationError, match=message):
        LeagueConfig.model_validate({**BASE, "attacker_sac": change})


def test_a_named_ensemble_cannot_drive_an_attacker_learner():
    phases = [{"side": "defender", "env_steps": 10}, {"side": "attacker", "env_steps": 10}]
    with pytest.raises(ValidationError, match="only a defender learner"):
        LeagueConfig.model_validate({**BASE, "phases": phases,
                                     "sampling": {"mode": "ensemble", "ensemble": "mix"}})
    # As the defender's own sampling it is accepted (the attackers keep `sampling`).
    LeagueConfig.model_validate({**BASE, "phases": phases,
                                 "defender_sampling": {"mode": "ensemble", "ensemble": "mix"}})


@pytest.mark.parametrize("change, location", [
    ({"colour": "red"}, "colour"),
    ({"phases": [{"side": "referee", "env_steps": 1}]}, "phases.0.side"),
    ({"phases": [{"side": "defender", "env_steps": 0}]}, "phases.0.env_steps"),
    ({"phases": [{"side": "defender", "env_steps": 10, "snapshot_every": 20}]}, "phases.0"),
    ({"phases": [{"side": "defender", "env_steps": 10, "steps": 5}]}, "phases.0.steps"),
    ({"phases": []}, "phases"),
    ({"name": "../escape"}, "name"),
    ({"name": "Upper"}, "name"),
    ({"env": {"n_defenders": 0}}, "env.n_defenders"),
    ({"sampling": {"mode": "best"}}, "sampling.mode"),
    ({"sampling": {"mode": "ensemble"}}, "sampling"),
    ({"sampling": {"weighting": "soft"}}, "sampling.weighting"),
    ({"defender_sampling": {"mode": "mixture", "scripted_weight": 2}},
     "defender_sampling.scripted_weight"),
    ({"defender_sampling": {"mode": "mixture", "shares": {"apf": 1.5}}},
     "defender_sampling.shares.apf"),
    ({"defender_sampling": {"mode": "mixture", "shares": {"Bad Name": 0.2}}},
     "defender_sampling.shares.Bad Name.[key]"),
    ({"defender_sampling": {"mode": "uniform", "shares": {"apf": 0.2}}}, "defender_sampling"),
    ({"defender_sampling": {"mode": "mixture", "shares": {"apf": 0.6, "feint": 0.6}}},
     "defender_sampling"),
    ({"evaluation": {"episodes_per_cell": -1}}, "evaluation.episodes_per_cell"),
])
def test_a_bad_key_or_value_names_its_field(change, location):
    assert location in _error_locations({**BASE, **change})


def test_training_errors_name_the_training_field():
    with pytest.raises(ValidationError, match=r"training\.sac\.batch_size"):
        LeagueConfig.model_validate({**BASE, "training": {"sac": {"batch_size": 0}}})
    with pytest.raises(ValidationError, match=r"training\.sac\.nonsense"):
        LeagueConfig.model_validate({**BASE, "training": {"sac": {"nonsense": 1}}})
    # Fields the league owns, or that would have no effect in a league, do not exist there.
    for owned in ("env", "total_steps", "opponents", "evaluation", "time_limit_minutes",
                  "checkpoint_every_steps", "name"):
        with pytest.raises(ValidationError, match=rf"training\.{owned}"):
            LeagueConfig.model_validate({**BASE, "training": {owned: {}}})


def test_defaults_put_the_database_in_the_league_directory(tmp_path):
    config = LeagueConfig.model_validate({**BASE, "root": str(tmp_path)})
    assert config.resolved_database_url == f"sqlite:///{tmp_path / 'alpha' / 'league.db'}"
    moved = config.model_copy(update={"root": tmp_path / "elsewhere"})
    assert moved.config_hash() == config.config_hash()  # where it lives is not what it is
    changed = LeagueConfig.model_validate({**BASE, "evaluation": {"seed": 7}})
    assert changed.config_hash() != config.config_hash()


def test_a_file_that_is_not_a_mapping_is_refused(tmp_path):
    path = tmp_path / "league.yaml"
    path.write_text(yaml.safe_dump(["not", "a", "mapping"]))
    with pytest.raises(ValueError, match="mapping"):
        load_league_config(path)
