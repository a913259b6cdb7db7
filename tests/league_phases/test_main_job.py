"""The main job's claims (README, `make main`), checked on its own run and its own output."""

from pathlib import Path

import yaml
from arboids.league import curves
from arboids.league.champion import champion
from arboids.league.cli import app
from arboids.league.services import leagues, matrix
from typer.testing import CliRunner

CONFIG = Path(__file__).parents[2] / "configs" / "league-quick.yaml"


def test_the_main_job_keeps_its_start_and_prints_the_gauntlet(ray_local, tmp_path):
    config = yaml.safe_load(CONFIG.read_text())
    config["root"] = str(tmp_path)
    path = tmp_path / "league-quick.yaml"
    path.write_text(yaml.safe_dump(config))
    result = CliRunner().invoke(app, ["start", str(path)])
    assert result.exit_code == 0, result.output
    output = result.output
    # The gauntlet beside APF for every defender snapshot, and the champion, at the end.
    table = output[output.index("defender snapshots on the evaluation seeds"):]
    assert all(name in table for name in ("apf", "g-feint-near", "g-feint-wide", "g-orbit-wide"))
    assert "defender-init" in table and "champion (best worst case):" in table
    # The league's defender stays near its start: every snapshot still holds APF and the
    # gauntlet (the start holds all four at 1.0), and the champion's worst case over APF, the
    # gauntlet and the whole matrix stays high.
    league = leagues.open_league(tmp_path, "quick")
    rows = curves.read_rows(league.directory / curves.EVALUATIONS_FILE)
    judged = [r for r in rows if r["side"] == "defender" and r["against"] != "frozen"]
    assert len({r["member"] for r in judged}) == 5 and len(judged) == 5 * 4
    assert min(float(r["defender_success"]) for r in judged) >= 0.8
    best = champion(league)
    assert best.worst >= 0.9 and best.candidates == 5
    current = matrix.matrix(league)
    # Every phase ran exactly its steps: the members are named by them.
    names = {m.name for m in current.defenders + current.attackers}
    assert {"defender-p0-1000", "defender-p0-2000", "attacker-p3-2000"} <= names
