"""Snapshots: save -> load gives identical deterministic actions; bad snapshots are refused."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from arboids.envs import core
from arboids.envs.config import EnvConfig
from arboids.envs.rollout import play
from arboids.envs.scripted import ScriptedController
from arboids.policies.controllers import Member, controller_for, shipped_policy
from arboids.policies.kinds import SIDES, module_spec
from arboids.policies.snapshot import (
    META_FILE,
    MODULE_FILE,
    export_actor,
    load_controller,
    load_module,
    save_snapshot,
)
from typer.testing import CliRunner

from arboids.cli import app

MODEL = {"hidden": 32}


@pytest.mark.parametrize("kind", ["arboids", "rp", "sac", "attacker_sac"])
def test_save_load_gives_identical_deterministic_actions(kind, tmp_path):
    module = module_spec(kind, MODEL).build()
    module.make_target_networks()
    save_snapshot(module, kind, MODEL, tmp_path / "snap")
    assert set(torch.load(tmp_path / "snap" / MODULE_FILE, weights_only=True)) == set(module.state_dict())
    loaded = load_module(tmp_path / "snap", side=SIDES[kind])
    _, obs = core.reset(EnvConfig(n_defenders=4), np.random.default_rng(1), 8)
    rows = obs.defender if SIDES[kind] == "defender" else obs.attacker
    original = load_controller(tmp_path / "snap", side=SIDES[kind])
    original.module = module
    np.testing.assert_array_equal(original(rows), controller_for(kind, tmp_path / "snap")(rows))
    assert type(loaded) is type(module)


def test_inference_only_state_round_trips(tmp_path):
    module = module_spec("arboids", MODEL).build()
    save_snapshot(module.get_state(inference_only=True), "arboids", MODEL, tmp_path)
    loaded = load_module(tmp_path)
    assert not hasattr(loaded, "qf")
    _, obs = core.reset(EnvConfig(), np.random.default_rng(2), 4)
    controller = load_controller(tmp_path)
    actions = controller(obs.defender)
    assert actions.shape == (4, 3, 2) and 0 <= controller.last_theta <= 1


def test_arboids_controller_plays_and_reports_theta(tmp_path):
    save_snapshot(module_spec("arboids", MODEL).build(), "arboids", MODEL, tmp_path)
    controller = controller_for("arboids", tmp_path)
    codes = play(EnvConfig(horizon_s=2.0), controller, ScriptedController("apf"), episodes=6, seed=0)
    assert codes.shape == (6,) and 0 <= controller.mean_theta <= 1


def test_scripted_kinds_need_no_directory_and_learned_ones_take_no_parameters(tmp_path):
    assert controller_for("boids", side="defender").side == "defender"
    assert controller_for("weave", params={"amplitude": 0.5}).side == "attacker"
    with pytest.raises(ValueError, match="plays the attacker side"):
        controller_for("apf", side="defender")
    save_snapshot(module_spec("rp", MODEL).build(), "rp", MODEL, tmp_path / "rp")
    with pytest.raises(ValueError, match="takes no parameters"):
        controller_for("rp", tmp_path / "rp", params={"gain": 1.0})


def test_bad_snapshots_are_refused(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_module(tmp_path / "missing")
    with pytest.raises(ValueError, match="needs a snapshot"):
        controller_for("arboids")
    save_snapshot(module_spec("rp", MODEL).build(), "rp", MODEL, tmp_path / "rp")
    with pytest.raises(ValueError, match="not 'arboids'"):
        controller_for("arboids", tmp_path / "rp")
    meta = json.loads((tmp_path / "rp" / META_FILE).read_text())
    (tmp_path / "rp" / META_FILE).write_text(json.dumps({**meta, "kind": "mystery"}))
    with pytest.raises(ValueError, match="policy kind 'mystery' is unknown"):
        load_module(tmp_path / "rp")
    with pytest.raises(ValueError, match="'apf' is scripted"):
        save_snapshot({}, "apf", {}, tmp_path / "x")


def test_export_keeps_the_actor_and_acts_identically(tmp_path):
    full = module_spec("arboids", {"hidden": 16}).build()
    full.make_target_networks()
    source = save_snapshot(full, "arboids", {"hidden": 16}, tmp_path / "full", env_steps=7)
    exported = export_actor(source, tmp_path / "actor")
    keys = torch.load(exported / "module.pt", weights_only=True).keys()
    assert keys and not any(k.startswith(("qf", "target_")) for k in keys)
    assert json.loads((exported / "meta.json").read_text())["env_steps"] == 7
    _, obs = core.reset(EnvConfig(), np.random.default_rng(0), 8)
    np.testing.assert_array_equal(load_controller(source)(obs.defender),
                                  load_controller(exported)(obs.defender))


def test_the_shipped_arboids_defender_loads_weights_only_and_is_small():
    shipped = Path(__file__).resolve().parents[2] / "policies" / "pretrained" / "arboids-quick"
    assert (shipped / "module.pt").stat().st_size < 400_000
    controller = controller_for("arboids", shipped)  # torch.load(weights_only=True) inside
    _, obs = core.reset(EnvConfig(), np.random.default_rng(1), 4)
    assert controller(obs.defender).shape == (4, 3, 2)


SHIPPED = sorted(path.name for path in (Path(__file__).resolve().parents[2] / "policies" /
                                        "pretrained").iterdir())


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_defender_loads_by_name_and_plays(name):
    defender = Member.named(f"pretrained:{name}", "defender")
    _, obs = core.reset(EnvConfig(), np.random.default_rng(2), 4)
    actions = defender.controller("defender")(obs.defender)
    assert actions.shape == (4, 3, 2) and np.all(np.abs(actions) <= 1.0)
    assert json.loads((Path(defender.path) / "meta.json").read_text())["side"] == "defender"


@pytest.mark.parametrize("name", ["arboids-zoo", "arboids-league", "arboids-lure",
                                  "arboids-exploiters", "arboids-fresh"])
def test_the_league_ready_defenders_ship_with_their_critics(name):
    # A league warm-starts from these and fine-tunes from its first update with their critics.
    weights = torch.load(shipped_policy(name) / "module.pt", weights_only=True)
    assert any(key.startswith("qf") for key in weights) and any(key.startswith("pi") for key in weights)


def test_a_name_stands_for_a_scripted_member_or_a_learned_one_by_its_directory(tmp_path):
    weave = Member.named("weave:amplitude=0.9,wavelength=8..12", "attacker")
    assert (weave.kind, weave.path, dict(weave.params)) == ("weave", None,
                                                             {"amplitude": 0.9, "wavelength": (8.0, 12.0)})
    shipped = Member.named("pretrained:arboids-quick", "defender")
    assert shipped.kind == "arboids" and Path(shipped.path) == shipped_policy("arboids-quick").resolve()
    # A checkpoint directory stands for its `side` snapshot, whose meta.json names the kind.
    save_snapshot(module_spec("attacker_sac", MODEL).build(), "attacker_sac", MODEL,
                  tmp_path / "step_1" / "attacker")
    frozen = Member.named(str(tmp_path / "step_1"), "attacker")
    assert (frozen.member_id, frozen.kind) == (str(tmp_path / "step_1"), "attacker_sac")
    assert frozen.path == str((tmp_path / "step_1" / "attacker").resolve())
    _, obs = core.reset(EnvConfig(), np.random.default_rng(3), 4)
    assert frozen.controller("attacker")(obs.attacker).shape == (4, 2)
    with pytest.raises(FileNotFoundError):
        Member.named(str(tmp_path / "step_1"), "defender")
    with pytest.raises(ValueError, match="plays the defender side"):
        shipped.controller("attacker")


def test_the_cli_evaluates_a_shipped_policy_by_name():
    result = CliRunner().invoke(app, ["evaluate", "--defender", "pretrained:arboids-quick",
                                      "--agility", "2.0", "--episodes", "8", "--json"])
    assert result.exit_code == 0, result.output
    [row] = json.loads(result.stdout.strip().splitlines()[0])["results"]
    assert row["episodes"] == 8 == row["capture"] + row["breach"] + row["collision"] + row["timeout"]
