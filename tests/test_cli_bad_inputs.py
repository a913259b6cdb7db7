"""Every command turns bad input into one clear line and a non-zero exit code, never a traceback.

Each row is a command line (through `arboids`, so `arboids league ...` too) and a fragment the
message must hold, naming the problem. No row is valid input, so nothing trains or plays.
"""

from __future__ import annotations

import pytest
import yaml
from arboids.league.config import LeagueConfig
from arboids.league.services import leagues
from typer.testing import CliRunner

from arboids.cli import app

PASSWORD = "s3cret-pw"
PHASES = [{"side": "defender", "env_steps": 10}]
# Files written into the test's folder: name -> text (bytes for a file that is not UTF-8).
FILES = {
    "malformed.yaml": "name: [unclosed\n",
    "empty.yaml": "",
    "list.yaml": "- name: alpha\n",
    "scalar.yaml": "42\n",
    "python.yaml": "!!python/object/apply:os.system ['echo pwned']\n",
    "binary.yaml": b"\xff\xfe\x00name",
    "unknown.yaml": yaml.safe_dump({"name": "beta", "phases": PHASES, "colour": "red"}),
    "side.yaml": yaml.safe_dump({"name": "beta", "phases": [{"side": "referee", "env_steps": 9}]}),
    "huge.yaml": "name: beta\nphases: [{side: defender, env_steps: 10000000000000000000}]\n",
    "float.yaml": "name: beta\nphases: [{side: defender, env_steps: 1.0e+19}]\n",
    "int32.yaml": "name: beta\nphases: [{side: defender, env_steps: 3000000000}]\n",
    "inf.yaml": "name: beta\nphases: [{side: defender, env_steps: 9}]\nenv: {current_std_xy: .inf}\n",
    "nan.yaml": "name: beta\nphases: [{side: defender, env_steps: 9}]\nevaluation: {seed: .nan}\n",
    "seed.yaml": "name: beta\nphases: [{side: defender, env_steps: 9}]\nevaluation: {seed: 1.0e+30}\n",
    "surrogate.yaml": 'name: "\\ud800"\nphases: [{side: defender, env_steps: 9}]\n',
    "ensemble.yaml": yaml.safe_dump({"name": "beta", "phases": PHASES,
                                     "sampling": {"mode": "ensemble", "ensemble": "mix"}}),
    "password.yaml": yaml.safe_dump({"name": "beta",
                                     "database_url": f"postgresql://u:{PASSWORD}@h/db"}),
    "train-unknown.yaml": yaml.safe_dump({"nonsense": 1}),
    "train-bad.yaml": yaml.safe_dump({"sac": {"gamma": 7}}),
    "train-strict.yaml": yaml.safe_dump({"sac": {"batch_size": "10"}}),
    "train-alias.yaml": "sac: &s {gamma: 0.9}\nprior: *s\n",
    # YAML that safe_load expands without end: a cycle, and 9^8 nodes from 342 bytes.
    "alias.yaml": "name: beta\nphases: &p [{side: defender, env_steps: 9}, *p]\n",
    "laughs.yaml": "a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n" + "".join(
        f"{c}: &{c} [{', '.join(['*' + p] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi")),
    "deep.yaml": "name: " + "[" * 5000 + "]" * 5000 + "\n",
    "big.yaml": "name: beta\n" + "# padding\n" * 120_000,
    "strict.yaml": "name: beta\nphases: [{side: defender, env_steps: 9}]\nenv: {agility: true}\n",
    "hidden.yaml": yaml.safe_dump({"name": "beta", "phases": PHASES,
                                   "training": {"model": {"hidden": 2147483647}}}),
    **{f"url-{index}.yaml": yaml.safe_dump({"name": "beta", "phases": PHASES, "database_url": url})
       for index, url in enumerate([
           "sqlite:///{workdir}/not-a-database.txt", "postgresql://u:pw@127.0.0.1:1/db",
           f"postgresql://u:{PASSWORD}@@localhost:1/db", f"postgresql://u@127.0.0.1:1/db?password={PASSWORD}",
           "mysql://u:pw@h/db", "not a url at all", "sqlite:///{workdir}/folder"])},
}

BAD_CONFIGS = [
    ("malformed.yaml", "not valid YAML"),
    ("empty.yaml", "an empty file"),
    ("list.yaml", "must be a mapping, got list"),
    ("scalar.yaml", "must be a mapping, got int"),
    ("python.yaml", "not valid YAML"),
    ("binary.yaml", "cannot read it"),
    ("unknown.yaml", "colour: Extra inputs are not permitted"),
    ("side.yaml", "phases.0.side"),
    ("huge.yaml", "phases.0.env_steps"),
    ("float.yaml", "phases.0.env_steps"),
    ("int32.yaml", "phases.0.env_steps"),
    ("inf.yaml", "env.current_std_xy: inf is not a finite number"),
    ("nan.yaml", "evaluation.seed: nan is not a finite number"),
    ("seed.yaml", "evaluation.seed"),
    ("surrogate.yaml", "name: the text is not valid Unicode"),
    ("ensemble.yaml", "sampling.mode=ensemble"),
    ("password.yaml", "phases: Field required"),
    ("folder", "cannot read it"),
    ("missing.yaml", "cannot read it"),
    ("alias.yaml", "aliases (*name) are not allowed"),
    ("laughs.yaml", "aliases (*name) are not allowed"),
    ("deep.yaml", "nest more than 32 deep"),
    ("big.yaml", "larger than 1,048,576 bytes"),
    ("strict.yaml", "env.agility"),
    ("hidden.yaml", "training.model.hidden"),
    *[(f"url-{index}.yaml", "database") for index in range(7)],
]

CASES = [
    *[(["league", command, name], fragment) for command in ("init", "start")
      for name, fragment in BAD_CONFIGS],
    (["league", "resume", "--root", "{empty}"], "there are 0 leagues"),
    (["league", "resume", "--league", "../up"], "invalid league name"),
    (["league", "status", "--league", "nope"], "no league 'nope'"),
    (["league", "ratings", "--league", "Alpha"], "invalid league name"),
    (["league", "matrix", "--episodes", "0"], "--episodes"),
    (["league", "matrix", "--plot", "x.txt"], "the suffix names the image format"),
    (["league", "matrix", "--plot", "folder"], "the suffix names the image format"),
    (["league", "matrix", "--plot", "missing/x.png"], "name a file in an existing folder"),
    (["league", "pool", "--side", "banana"], "'banana' is not one of"),
    (["league", "import", "{link}", "--name", "mine"], "is a link"),
    (["league", "matrix", "--fill", "--episodes", "10000000000000000000"], "--episodes"),
    (["league", "evaluate", "ghost"], "no member 'ghost'"),
    (["league", "evaluate", "boids", "--against", "no-mix"], "no ensemble 'no-mix'"),
    (["league", "exploit", "boids", "--steps", "0"], "--steps"),
    (["league", "exploit", "boids", "--steps", "10000000000000000000"], "--steps"),
    (["league", "exploit", "apf", "--steps", "10"], "needs a defender"),
    (["league", "import", "{empty}", "--name", "mine"], "not a loadable snapshot"),
    (["league", "import", "missing.yaml", "--name", "mine"], "not a snapshot directory"),
    (["league", "ensemble", "create", "mix", "apf=inf"], "finite"),
    (["league", "ensemble", "create", "mix", "apf=nan"], "must be > 0"),
    (["league", "ensemble", "create", "Mix", "apf=1"], "invalid ensemble name"),
    (["league", "ensemble", "show", "nothing"], "no ensemble 'nothing'"),
    (["evaluate", "--defender", "{empty}"], "not a loadable snapshot"),
    (["evaluate", "--attacker", "{empty}"], "not a loadable snapshot"),
    (["evaluate", "--defender", "missing"], "neither a scripted defender"),
    (["evaluate", "--defender", "pretrained:nothing"], "neither a scripted defender"),
    (["evaluate", "--attacker", "pretrained:arboids-quick"], "plays the defender side"),
    (["evaluate", "--attacker", "boids"], "plays the defender side"),
    (["evaluate", "--agility", "fast"], "comma-separated numbers"),
    (["evaluate", "--agility", "-1"], "positive numbers"),
    (["evaluate", "--protocol", "moon"], "protocol"),
    (["evaluate", "--defenders", "0"], "--defenders"),
    (["evaluate", "--plot", "x.txt"], "the suffix names the image format"),
    (["episode", "--defender", "{empty}"], "not a loadable snapshot"),
    (["train", "--config", "malformed.yaml"], "while parsing"),
    (["train", "--config", "list.yaml"], "must be a mapping"),
    (["train", "--config", "train-unknown.yaml"], "nonsense: Extra inputs are not permitted"),
    (["train", "--config", "train-bad.yaml"], "sac.gamma"),
    (["train", "--config", "train-strict.yaml"], "sac.batch_size"),
    (["train", "--config", "train-alias.yaml"], "aliases (*name) are not allowed"),
    (["train", "--config", "binary.yaml"], "can't decode"),
    (["train", "--config", "folder"], "is a directory"),
    (["train", "--config", "missing.yaml"], "does not exist"),
    (["serve", "--port", "0"], "--port"),
    (["serve", "--root", "empty.yaml"], "File exists"),
    (["serve", "--root", "empty.yaml/leagues"], "Not a directory"),
]


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """The bad files, an empty folder, and one valid league under ./leagues, in the cwd."""
    for name, content in FILES.items():
        path = tmp_path / name
        path.write_bytes(content) if isinstance(content, bytes) else path.write_text(
            content.replace("{workdir}", str(tmp_path)))
    (tmp_path / "folder").mkdir()
    (tmp_path / "empty").mkdir()
    (tmp_path / "not-a-database.txt").write_text("these bytes are not SQLite's\n")
    (tmp_path / "link").symlink_to(tmp_path / "empty")
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("ARBOIDS_LEAGUE_ROOT", raising=False)
    monkeypatch.delenv("ARBOIDS_DATABASE_URL", raising=False)
    leagues.create_league(LeagueConfig(name="alpha", phases=PHASES))
    yield tmp_path
    leagues.close_databases()


@pytest.mark.parametrize("args, fragment", CASES, ids=[" ".join(a) for a, _ in CASES])
def test_bad_input_is_one_clear_line_and_a_non_zero_exit(workdir, args, fragment):
    args = [arg.replace("{empty}", str(workdir / "empty")).replace("{link}", str(workdir / "link"))
            for arg in args]
    # No token from the environment: `serve` then makes its token file under --root.
    result = CliRunner().invoke(app, args, env={"COLUMNS": "300", "ARBOIDS_API_TOKEN": None})
    assert result.exit_code == 2, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exc_info
    assert "Traceback" not in result.output
    assert fragment in result.output, result.output
    assert PASSWORD not in result.output
    assert leagues.list_leagues(workdir / "leagues") == ["alpha"]  # nothing half-made


def test_a_short_api_token_is_refused_in_one_line(workdir):
    result = CliRunner().invoke(app, ["serve"], env={"ARBOIDS_API_TOKEN": "short"})
    assert result.exit_code == 2 and "at least 16 characters" in result.output
