"""docker-compose.yml stays consistent with the code: its commands exist, its services agree.

Docker does not run here, so the file is checked statically: every command is resolved through
the real click/typer command tree of its program, and every option it passes must exist there.
"""

from __future__ import annotations

import re
from importlib.metadata import entry_points
from pathlib import Path

import pytest
import typer
import yaml
from sqlalchemy import make_url
from typer.testing import CliRunner

REPO = Path(__file__).resolve().parents[2]


def _interpolate(text: str) -> str:
    """What compose does with ${VAR}, ${VAR:-default} and ${VAR:?message}: a stand-in value."""
    return re.sub(r"\$\{(\w+)(?::?[-?][^}]*)?\}", lambda m: f"value-of-{m.group(1)}", text)


COMPOSE = yaml.safe_load(_interpolate((REPO / "docker-compose.yml").read_text()))
SERVICES = COMPOSE["services"]
COMMANDS = {name: service["command"] for name, service in SERVICES.items() if "command" in service}


def _is_group(command) -> bool:
    # Typer ships its own copy of click, so its groups are not click.Group instances.
    return isinstance(getattr(command, "commands", None), dict)


def _program(name: str):
    if name == "arboids":
        from arboids.cli import app
        return typer.main.get_command(app)
    if name == "ray":
        from ray.scripts.scripts import cli
        return cli
    raise AssertionError(f"docker-compose.yml runs {name!r}, which this test does not know")


def _resolve(argv: list[str]) -> tuple[object, list[str], list[str]]:
    """(command reached, its path, the arguments left) for argv = [program, sub, ..., --opts]."""
    command, path, rest = _program(argv[0]), [], list(argv[1:])
    while _is_group(command) and rest and not rest[0].startswith("-"):
        assert rest[0] in command.commands, f"{' '.join(argv)}: no subcommand {rest[0]!r}"
        path.append(rest[0])
        command = command.commands[rest.pop(0)]
    return command, path, rest


def test_the_compose_file_runs_commands():
    assert {"ray-head", "ray-worker", "api"} <= COMMANDS.keys()


@pytest.mark.parametrize("service", sorted(COMMANDS))
def test_every_command_and_option_exists(service):
    argv = COMMANDS[service]
    assert isinstance(argv, list), f"{service}: use the exec (list) form of command"
    scripts = {ep.name for ep in entry_points(group="console_scripts")}
    assert argv[0] in scripts, f"{service}: {argv[0]!r} is not an installed console script"
    command, _, rest = _resolve(argv)
    assert not _is_group(command), f"{service}: {argv} names a group, not a command"
    known = {opt for param in command.params for opt in param.opts + param.secondary_opts}
    for arg in rest:
        if arg.startswith("--"):
            assert arg.split("=")[0] in known, f"{service}: {command.name} has no option {arg}"


def test_arboids_commands_answer_help():
    from arboids.cli import app

    for service, argv in COMMANDS.items():
        if argv[0] == "arboids":
            _, path, _ = _resolve(argv)
            result = CliRunner().invoke(app, [*path, "--help"])
            assert result.exit_code == 0, f"{service}: {result.output}"


def test_every_container_of_the_image_shares_the_league_volume():
    built = {name: s for name, s in SERVICES.items() if "build" in s}
    assert set(built) == {"ray-head", "ray-worker", "api"}
    for name, service in built.items():
        mounts = dict(volume.split(":", 1) for volume in service["volumes"])
        root = service["environment"]["ARBOIDS_LEAGUE_ROOT"]
        assert mounts.get("leagues") == root, f"{name} does not mount the leagues volume at {root}"
    assert "leagues" in COMPOSE["volumes"]


def test_workers_and_jobs_find_the_ray_head():
    head = _resolve(COMMANDS["ray-head"])[2]
    assert "--head" in head
    port = head[head.index("--port") + 1]
    worker = COMMANDS["ray-worker"]
    assert worker[worker.index("--address") + 1] == f"ray-head:{port}"
    assert SERVICES["api"]["environment"]["RAY_ADDRESS"] == f"ray-head:{port}"
    assert SERVICES["ray-worker"]["deploy"]["replicas"] >= 1  # and --scale ray-worker=N


def test_the_api_submits_its_jobs_to_the_ray_heads_job_api():
    head = _resolve(COMMANDS["ray-head"])[2]
    job_api = f"http://ray-head:{head[head.index('--dashboard-port') + 1]}"
    api = SERVICES["api"]
    assert api["environment"]["RAY_API_SERVER_ADDRESS"] == job_api
    # Served to the other containers, never published on the host.
    assert head[head.index("--dashboard-host") + 1] == "0.0.0.0"
    assert "ports" not in SERVICES["ray-head"]
    assert api["depends_on"]["ray-head"]["condition"] == "service_started"


def test_every_ray_node_and_client_shares_one_auth_token():
    for name in ("ray-head", "ray-worker", "api"):
        environment = SERVICES[name]["environment"]
        assert environment["RAY_AUTH_MODE"] == "token"
        assert environment["RAY_AUTH_TOKEN"] == "value-of-RAY_AUTH_TOKEN", name


def test_the_api_reaches_postgres_and_is_guarded():
    api, postgres = SERVICES["api"], SERVICES["postgres"]["environment"]
    url = make_url(api["environment"]["ARBOIDS_DATABASE_URL"])
    assert (url.host, url.username, url.database) == ("postgres", postgres["POSTGRES_USER"],
                                                      postgres["POSTGRES_DB"])
    assert url.password == postgres["POSTGRES_PASSWORD"]
    assert api["depends_on"]["postgres"]["condition"] == "service_healthy"
    assert api["environment"]["ARBOIDS_API_TOKEN"] == "value-of-ARBOIDS_API_TOKEN"
    assert all(port.startswith("127.0.0.1:") for port in api["ports"])
    command = COMMANDS["api"]
    assert command[command.index("--port") + 1] == api["ports"][0].rsplit(":", 1)[1]


def test_the_dockerfile_copies_what_exists():
    dockerfile = (REPO / "Dockerfile").read_text()
    sources = [word for line in dockerfile.splitlines() if line.startswith("COPY ")
               for word in line.split()[1:-1]]
    assert sources and all((REPO / source).exists() for source in sources), sources
