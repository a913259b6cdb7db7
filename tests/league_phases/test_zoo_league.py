"""Zoo attackers as pool members, and a gauntlet that every defender snapshot plays but no
learner ever trains against."""

import pytest
from arboids.league import curves, phases
from arboids.league.config import LeagueConfig
from arboids.league.services import leagues, pool
from pydantic import ValidationError
from tiny_league import tiny_config

ZOO = [{"kind": "weave"}, {"name": "feint-wide", "kind": "feint", "params": {"offset": [25, 35]}}]
GAUNTLET = [{"name": "g-orbit", "kind": "orbit",
             "params": {"radius": 22.0, "direction": 1.0, "cone": 0.9}}]


@pytest.fixture(scope="module")
def zoo_league(ray_local, tmp_path_factory):
    root = tmp_path_factory.mktemp("leagues")
    league = leagues.create_league(tiny_config(root, "zoo", [
        {"side": "defender", "env_steps": 1000}], zoo=ZOO, gauntlet=GAUNTLET))
    algo, _ = phases.start_learner(league, "defender", 0)
    try:
        drawn = set()
        for _ in range(3):
            algo.train()
            drawn |= set(algo.env_runner.row_opponent)
    finally:
        algo.stop()
    phases.run_phase(league, leagues.next_phase(league))
    return league, drawn


def test_zoo_members_join_the_attacker_pool_with_their_parameters(zoo_league):
    league, _ = zoo_league
    members = {m.name: m for m in pool.pool(league, "attacker")}
    assert {"apf", "weave", "feint-wide"} <= set(members)
    assert members["feint-wide"].kind == "feint" and members["feint-wide"].params == {
        "offset": [25.0, 35.0]}
    assert pool.player(league, members["feint-wide"]).controller("attacker").low[0] == 25.0


def test_the_learner_draws_zoo_members_and_never_a_gauntlet_one(zoo_league):
    league, drawn = zoo_league
    assert {"weave", "feint-wide"} & drawn
    assert "g-orbit" not in drawn
    assert "g-orbit" not in {o["name"] for o in phases.opponents_of(league, "defender")}


def test_every_defender_snapshot_plays_the_gauntlet_on_the_evaluation_seeds(zoo_league):
    league, _ = zoo_league
    rows = curves.read_rows(league.directory / curves.EVALUATIONS_FILE)
    gauntlet = [r for r in rows if r["against"] == "gauntlet"]
    assert [(r["member"], r["opponent"]) for r in gauntlet] == [("defender-p0-1000", "g-orbit")]
    series = curves.curve_rows(league)
    assert series["gauntlet-worst"][0]["defender_success"] == gauntlet[0]["defender_success"]
    assert int(series["gauntlet-mean"][0]["episodes"]) == int(gauntlet[0]["episodes"])


@pytest.mark.parametrize("extra, message", [
    ({"zoo": [{"kind": "boids"}]}, "not a scripted attacker"),
    ({"zoo": [{"kind": "weave", "params": {"volume": 1}}]}, "no parameter 'volume'"),
    ({"zoo": [{"kind": "weave"}], "gauntlet": [{"kind": "weave"}]}, "unique"),
    ({"gauntlet": [{"name": "apf", "kind": "rush"}]}, "unique"),
])
def test_bad_zoo_and_gauntlet_entries_are_refused(tmp_path, extra, message):
    with pytest.raises(ValidationError, match=message):
        LeagueConfig.model_validate({"name": "x", "root": str(tmp_path),
                                     "phases": [{"side": "defender", "env_steps": 10}], **extra})
