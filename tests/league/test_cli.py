"""`arboids league ...` through typer's CliRunner (no Ray: commands that play are API-tested)."""

from __future__ import annotations

import json

import pytest
import yaml
from arboids.league.cli import app
from arboids.league.services import leagues
from typer.testing import CliRunner

runner = CliRunner()


@pytest.fixture
def root(tmp_path):
    config = {"name": "alpha", "root": str(tmp_path / "leagues"),
              "phases": [{"side": "defender", "env_steps": 10}]}
    path = tmp_path / "alpha.yaml"
    path.write_text(yaml.safe_dump(config))
    result = runner.invoke(app, ["init", str(path)])
    assert result.exit_code == 0, result.output
    yield tmp_path / "leagues"
    leagues.close_databases()


def _run(root, *args):
    return runner.invoke(app, [*args, "--root", str(root)])


def test_a_new_league_shows_its_pool_and_phases(root):
    pool = json.loads(_run(root, "pool", "--json").output)
    assert [(m["name"], m["side"]) for m in pool] == [("boids", "defender"), ("apf", "attacker")]
    status = json.loads(_run(root, "status", "--json").output)
    assert [(p["side"], p["status"]) for p in status["phases"]] == [("defender", "pending")]
    assert (status["cells_played"], status["cells_total"]) == (0, 1)


def test_ensembles_are_created_and_shown_with_normalised_weights(root):
    created = _run(root, "ensemble", "create", "mix", "apf=3")
    assert created.exit_code == 0, created.output
    shown = _run(root, "ensemble", "show", "mix", "--json")
    assert json.loads(shown.output) == {"mix": {"apf": 1.0}}


@pytest.mark.parametrize("args, message", [
    (["ensemble", "create", "mix", "boids=1"], "must be attackers"),
    (["ensemble", "create", "mix", "apf=heavy"], "bad weight"),
    (["ensemble", "create", "mix", "apf=0"], "must be > 0"),
    (["ensemble", "show", "nothing"], "no ensemble 'nothing'"),
    (["pool", "--league", "../other"], "invalid league name"),
    (["evaluate", "ghost"], "no member 'ghost'"),
    (["evaluate", "boids", "--against", "fly"], "no ensemble 'fly'"),
    (["evaluate", "boids", "--against", "fly:speed=2"], "'fly' is not a scripted attacker"),
    (["evaluate", "boids", "--against", "boids:"], "'boids' is not a scripted attacker"),
    (["evaluate", "boids", "--against", "weave:speed=2"], "weave has no parameter 'speed'"),
    (["evaluate", "boids", "--against", "weave:amplitude=2..1"], "low <= high"),
    (["evaluate", "boids", "--against", "weave:amplitude=1e3"], "plain decimal numbers"),
    (["evaluate", "boids", "--against", "Weave"], "is not \"pool\", an ensemble name"),
    (["evaluate", "apf", "--against", "weave"], "a scripted attacker plays defenders"),
])
def test_refusals_exit_2_with_a_message(root, args, message):
    result = _run(root, *args)
    assert result.exit_code == 2
    assert message in result.output
    assert len(result.output.strip().splitlines()) == 1, result.output  # one line, no traceback


def test_an_unloadable_snapshot_is_not_imported(root, tmp_path):
    bogus = tmp_path / "bogus"
    bogus.mkdir()
    (bogus / "meta.json").write_text('{"kind": "attacker_sac", "model_config": {}}')
    (bogus / "module.pt").write_bytes(b"not a torch file")
    result = _run(root, "import", str(bogus), "--name", "bogus")
    assert result.exit_code == 2 and "not a loadable snapshot" in result.output
    assert "bogus" not in [m["name"] for m in json.loads(_run(root, "pool", "--json").output)]


def test_a_saved_snapshot_is_imported_as_an_attacker(root, tmp_path):
    from arboids.policies.kinds import module_spec
    from arboids.policies.snapshot import save_snapshot

    config = {"hidden": 16}
    module = module_spec("attacker_sac", config, inference_only=True).build()
    source = save_snapshot(module, "attacker_sac", config, tmp_path / "mine")
    result = _run(root, "import", str(source), "--name", "mine")
    assert result.exit_code == 0, result.output
    [member] = [m for m in json.loads(_run(root, "pool", "--json").output) if m["name"] == "mine"]
    assert (member["side"], member["kind"], member["phase"]) == ("attacker", "attacker_sac", None)
    copied = root / "alpha" / "snapshots" / "mine"
    assert sorted(p.name for p in copied.iterdir()) == ["meta.json", "module.pt"]


@pytest.mark.parametrize("linked", ["module.pt", "meta.json"])
def test_a_snapshot_with_a_link_is_not_imported(root, tmp_path, linked):
    from arboids.policies.kinds import module_spec
    from arboids.policies.snapshot import save_snapshot

    config = {"hidden": 16}
    module = module_spec("attacker_sac", config, inference_only=True).build()
    real = save_snapshot(module, "attacker_sac", config, tmp_path / "real")
    linking = tmp_path / "linking"
    linking.mkdir()
    for name in ("module.pt", "meta.json"):
        target = linking / name
        target.symlink_to(real / name) if name == linked else target.write_bytes(
            (real / name).read_bytes())
    result = _run(root, "import", str(linking), "--name", "linked")
    assert result.exit_code == 2 and f"{linked} is a link" in result.output
    assert "linked" not in [m["name"] for m in json.loads(_run(root, "pool", "--json").output)]
    assert not (root / "alpha" / "snapshots" / "linked").exists()


def test_the_nash_view_prints_the_equilibrium_mix_apart_from_each_members_score(capsys):
    from arboids.league.cli import _print_ratings
    from arboids.league.services.views import NashPublic, RatingsPublic

    nash = NashPublic(value=0.97, defender_mixture={"d-final": 0.6, "boids": 0.0, "d-init": 0.4},
                      attacker_mixture={"apf": 0.97, "a-1": 0.03},
                      defender_scores={"d-final": 0.97, "boids": 0.56, "d-init": 0.96},
                      attacker_scores={"apf": 0.03, "a-1": 0.03}, left_out=[])
    _print_ratings(RatingsPublic(defender=[], attacker=[], nash=nash))
    lines = capsys.readouterr().out.splitlines()
    assert "  defender mix: d-final 60%, d-init 40%" in lines  # boids plays no part in it
    assert "  defenders against the other side's mix: d-final 97%, d-init 96%, boids 56%" in lines
    assert "  attacker mix: apf 97%, a-1 3%" in lines


def test_the_champion_is_the_best_worst_case_not_the_newest(root):
    from arboids.league import curves

    def row(member: str, against: str, opponent: str, success: float) -> dict:
        return {"phase": 0, "side": "defender", "member": member, "phase_steps": 10,
                "league_steps": 10, "against": against, "opponent": opponent, "episodes": 100,
                "defender_success": success, "attacker_success": 1 - success,
                "capture": int(100 * success), "timeout": 0, "breach": 100 - int(100 * success),
                "collision": 0, "passed": 0}

    curves.append_rows(root / "alpha" / curves.EVALUATIONS_FILE, curves.EVALUATION_COLUMNS, [
        row("defender-p0-5", "scripted", "apf", 0.90), row("defender-p0-5", "gauntlet", "g", 0.85),
        row("defender-p0-10", "scripted", "apf", 0.99), row("defender-p0-10", "gauntlet", "g", 0.60),
        row("defender-p0-10", "frozen", "attacker-x", 0.10)])  # frozen rows are not judged
    best = json.loads(_run(root, "champion", "--json").output)
    assert (best["member"], best["worst"], best["worst_opponent"]) == ("defender-p0-5", 0.85, "g")
    assert best["candidates"] == 2
    taken = root / "taken"
    taken.mkdir()
    refused = _run(root, "champion", "--export", str(taken))
    assert refused.exit_code == 2 and "exists" in refused.output


def test_a_league_without_evaluated_defenders_has_no_champion(root):
    result = _run(root, "champion")
    assert result.exit_code == 2 and "no evaluated defender snapshot" in result.output


def _rate(root, league: str = "alpha") -> None:
    """Two learned defenders and an attacker, their matrix played and rated, without playing:
    defender-top beats both attackers every time, defender-steady three times in four. On the
    evaluation seeds defender-top falls to 50% against the gauntlet and defender-steady holds
    80%, so the champion (the best worst case) is defender-steady, second on the board."""
    from arboids.league import curves
    from arboids.league.services import ratings
    from arboids.league.storage import repository

    from arboids.stats import OutcomeCounts

    handle = leagues.open_league(root, league)
    with handle.sessions.begin() as session:
        ids = {m.name: m.id for m in repository.list_members(session=session,
                                                             league_id=handle.league_id)}
        for name, side, kind in (("defender-top", "defender", "sac"),
                                 ("defender-steady", "defender", "sac"),
                                 ("attacker-x", "attacker", "attacker_sac")):
            ids[name] = repository.add_member(session=session, league_id=handle.league_id,
                                              name=name, side=side, kind=kind, phase=0).id
        for defender, wins in (("boids", 4), ("defender-top", 16), ("defender-steady", 12)):
            for attacker in ("apf", "attacker-x"):
                repository.record_match(
                    session=session, defender_id=ids[defender], attacker_id=ids[attacker],
                    seed=0, counts=OutcomeCounts(episodes=16, capture=wins, timeout=0,
                                                 breach=16 - wins, collision=0, passed=0))
    ratings.update_ratings(handle)

    def row(member: str, against: str, opponent: str, success: float) -> dict:
        return {"phase": 0, "side": "defender", "member": member, "phase_steps": 10,
                "league_steps": 10, "against": against, "opponent": opponent, "episodes": 10,
                "defender_success": success, "attacker_success": 1 - success,
                "capture": int(10 * success), "timeout": 0, "breach": 10 - int(10 * success),
                "collision": 0, "passed": 0}

    curves.append_rows(handle.directory / curves.EVALUATIONS_FILE, curves.EVALUATION_COLUMNS, [
        row("defender-top", "scripted", "apf", 1.0), row("defender-top", "gauntlet", "g", 0.5),
        row("defender-steady", "scripted", "apf", 0.9),
        row("defender-steady", "gauntlet", "g", 0.8)])


def test_the_ratings_mark_the_champion_not_the_top_of_the_board(root):
    result = _run(root, "ratings", "--json")
    assert result.exit_code == 0, result.output
    assert not json.loads(result.output)["defender"]  # nothing rated, nothing evaluated yet
    _rate(root)
    public = json.loads(_run(root, "ratings", "--json").output)
    board = [(r["member"], r["champion"]) for r in public["defender"]]
    assert board == [("defender-top", False), ("defender-steady", True), ("boids", False)]
    assert not any(r["champion"] for r in public["attacker"])
    assert {"member", "role", "mu", "sigma", "ordinal", "updated_at"} <= public["defender"][0].keys()
    lines = _run(root, "ratings").output.splitlines()
    marked = [line for line in lines if "champion" in line]
    assert len(marked) == 1 and "defender-steady" in marked[0], lines
    assert json.loads(_run(root, "champion", "--json").output)["member"] == "defender-steady"


def test_a_rated_league_without_evaluations_marks_no_champion(root):
    _rate(root)
    (root / "alpha" / "evaluations.csv").unlink()
    result = _run(root, "ratings", "--json")
    assert result.exit_code == 0, result.output
    public = json.loads(result.output)
    assert public["defender"] and not any(r["champion"] for r in public["defender"])
    assert "champion" not in _run(root, "ratings").output


def test_the_exported_champion_is_a_snapshot_arboids_export_takes(root, tmp_path):
    from arboids.league import curves
    from arboids.policies.kinds import module_spec
    from arboids.policies.snapshot import save_snapshot

    from arboids.cli import app as arboids_app

    config = {"hidden": 16}
    module = module_spec("sac", config, inference_only=False).build()
    source = save_snapshot(module, "sac", config, tmp_path / "mine")
    assert _run(root, "import", str(source), "--name", "defender-mine").exit_code == 0
    curves.append_rows(root / "alpha" / curves.EVALUATIONS_FILE, curves.EVALUATION_COLUMNS, [{
        "phase": 0, "side": "defender", "member": "defender-mine", "phase_steps": 0,
        "league_steps": 0, "against": "scripted", "opponent": "apf", "episodes": 10,
        "defender_success": 0.9, "attacker_success": 0.1, "capture": 9, "timeout": 0,
        "breach": 1, "collision": 0, "passed": 0}])
    exported = tmp_path / "champion"
    result = _run(root, "champion", "--export", str(exported))
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in exported.iterdir()) == ["meta.json", "module.pt"]
    actor = tmp_path / "actor"
    result = runner.invoke(arboids_app, ["export", str(exported), str(actor)])
    assert result.exit_code == 0, result.output
    assert (actor / "module.pt").stat().st_size < (exported / "module.pt").stat().st_size


@pytest.fixture
def zoo_root(tmp_path):
    """A league whose evaluation seeds play 12 episodes, 5 at a time."""
    config = {"name": "zoo", "root": str(tmp_path / "leagues"),
              "phases": [{"side": "defender", "env_steps": 10}],
              "evaluation": {"snapshot_episodes": 12, "batch": 5, "seed": 7}}
    path = tmp_path / "zoo.yaml"
    path.write_text(yaml.safe_dump(config))
    assert runner.invoke(app, ["init", str(path)]).exit_code == 0
    yield tmp_path / "leagues"
    leagues.close_databases()


def test_a_defender_is_evaluated_against_a_zoo_spec_on_the_evaluation_seeds(zoo_root):
    from arboids.envs.rollout import count_outcomes, play
    from arboids.envs.scripted import ScriptedController

    spec = "weave:amplitude=0.9,wavelength=8..12"
    result = _run(zoo_root, "evaluate", "boids", "--against", spec, "--json")
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout[result.stdout.index("{"):])
    assert (report["member"], report["side"], report["against"], report["scripted"]) == (
        "boids", "defender", spec, True)
    cell = report["opponents"][spec]
    assert cell["episodes"] == 12
    assert cell["defender_successes"] == cell["capture"] + cell["timeout"]
    assert cell["capture"] + cell["timeout"] + cell["breach"] + cell["collision"] \
        + cell["passed"] == 12
    # The episodes every snapshot plays against APF and the gauntlet: the seed, count and batch
    # of `evaluation`, on the league's env.
    handle = leagues.open_league(zoo_root, "zoo")
    expected = count_outcomes(play(
        handle.config.env, ScriptedController("boids"),
        ScriptedController("weave", {"amplitude": 0.9, "wavelength": (8.0, 12.0)}), 12, 7, 5))
    assert {k: cell[k] for k in ("capture", "timeout", "breach", "collision", "passed")} == {
        k: getattr(expected, k) for k in ("capture", "timeout", "breach", "collision", "passed")}
    # Stored nowhere: the matrix and the ratings are as they were.
    assert json.loads(_run(zoo_root, "matrix", "--json").output)["cells"] == []
    assert json.loads(_run(zoo_root, "ratings", "--json").output)["defender"] == []
    table = _run(zoo_root, "evaluate", "boids", "--against", "weave:")
    assert table.exit_code == 0, table.output
    assert "boids (defender) against weave on the evaluation seeds (seed 7)" in table.output
    assert "of 12 episodes (capture" in table.output
