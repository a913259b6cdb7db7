"""Config numbers are strict and bounded in every section, and a learner that cannot fit in
this machine's memory is refused with its estimate before anything starts."""

from __future__ import annotations

from pathlib import Path

import pytest
from arboids.league.config import LeagueConfig, load_league_config
from arboids.league.errors import LeagueError
from arboids.league.services import leagues
from pydantic import ValidationError

from arboids.training import config as training_config

CONFIGS = Path(__file__).parents[1] / "configs"
PHASES = [{"side": "defender", "env_steps": 10}]
LOOSE = [("env", "agility"), ("env", "n_defenders"),
         ("training", "seed"), ("training.sac", "batch_size"), ("training.sac", "actor_lr"),
         ("training.runners", "learners")]
TOO_BIG = [("training.model", "hidden", 2147483647), ("training.sac", "batch_size", 10**9),
           ("training.sac", "buffer_size", 2147483647)]


def _config(section: str, field: str, value) -> dict:
    document = {"name": "beta", "phases": PHASES}
    where = document
    for part in section.split("."):
        where = where.setdefault(part, {})
    where[field] = value
    return document


@pytest.mark.parametrize("section, field", LOOSE)
@pytest.mark.parametrize("value", [True, "10"])
def test_a_number_is_never_taken_from_a_bool_or_a_string(section, field, value):
    with pytest.raises(ValidationError) as error:
        LeagueConfig.model_validate(_config(section, field, value))
    assert {".".join(map(str, e["loc"][:len(section.split(".")) + 1]))
            for e in error.value.errors()} == {f"{section}.{field}"}


@pytest.mark.parametrize("section, field, value", TOO_BIG)
def test_sizes_are_bounded(section, field, value):
    with pytest.raises(ValidationError, match=f"{section}.{field}".replace(".", r"\.")):
        LeagueConfig.model_validate(_config(section, field, value))


def test_the_number_of_phases_is_bounded():
    document = {"name": "beta", "phases": PHASES * 257}
    with pytest.raises(ValidationError, match="phases"):
        LeagueConfig.model_validate(document)
    assert len(LeagueConfig.model_validate({"name": "beta", "phases": PHASES * 256}).phases) == 256


def test_an_agility_range_is_still_a_list_of_numbers():
    config = LeagueConfig.model_validate(_config("env", "agility", [1.5, 3]))
    assert config.env.agility_range == (1.5, 3.0)


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("*.yaml")), ids=lambda path: path.name)
def test_the_shipped_configs_load_and_fit_a_small_machine(path, monkeypatch):
    monkeypatch.setattr(training_config, "machine_memory", lambda: 2**31)
    if path.name.startswith("league-"):
        config = load_league_config(path)
        settings, env = config.training, config.env
    else:
        settings = training_config.load_config(path)
        env = settings.env
    training_config.check_fits_memory(settings, env)


def test_a_league_too_big_for_the_machine_is_refused_with_its_estimate(tmp_path, monkeypatch):
    monkeypatch.setattr(training_config, "machine_memory", lambda: 2**30)
    monkeypatch.delenv("ARBOIDS_DATABASE_URL", raising=False)
    config = LeagueConfig.model_validate({**_config("training.sac", "buffer_size", 10_000_000),
                                          "root": str(tmp_path)})
    with pytest.raises(LeagueError, match=r"needs about 1\.\d GiB .* this machine's 1\.0 GiB"):
        leagues.create_league(config)
    assert not (tmp_path / "beta").exists()  # refused before anything was made
