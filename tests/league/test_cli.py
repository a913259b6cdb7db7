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
])
def test_refusals_exit_2_with_a_message(root, args, message):
    result = _run(root, *args)
    assert result.exit_code == 2
    assert message in result.output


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
