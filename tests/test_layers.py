"""The package's layers point one way, read from the source with `ast` (no module is imported).

A module may import its own layer and the layers listed before it, at module level or inside a
function alike: a function-level import is still a dependency, only a later one. Layers, lowest
first, and why each sits where it does:
"""

from __future__ import annotations

import ast
import sys
import tomllib
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

LAYERS: list[tuple[str, tuple[str, ...], str]] = [
    ("shared", ("arboids", "arboids.config_files", "arboids.stats"),
     "reading config files and the statistics every layer reports: no simulator, no Ray"),
    ("envs", ("arboids.envs",), "the simulator, which knows nothing of learning"),
    ("policies", ("arboids.policies",), "RLModules and controllers over the simulator's observations"),
    ("training", ("arboids.training", "arboids.ray_connect"),
     "SAC on the batched runner, with the frozen opponents and the sampler it draws them by"),
    ("domain", ("arboids.league", "arboids.league.domain", "arboids.league.errors"),
     "the league's pure rules, names and bounds, and the refusals every league layer raises"),
    ("storage", ("arboids.league.storage", "arboids.league.config", "arboids.league.lock"),
     "what a league keeps: its YAML config, its database and files, its writer's lock"),
    ("services", ("arboids.league.services", "arboids.league.evaluation", "arboids.league.phases",
                  "arboids.league.warm_start", "arboids.league.curves", "arboids.league.champion",
                  "arboids.league.probe"),
     "the operations and views every front end shares, and the engines they run"),
    ("web", ("arboids.league.web",),
     "the server's settings and refusal answers, which the HTTP API and the dashboard share"),
    ("front ends", ("arboids.league.dashboard", "arboids.league.api", "arboids.league.cli",
                    "arboids.cli"),
     "the ways in: none may import another, but for the uses below (the job worker is `league.cli`)"),
]
# Front ends are siblings; these are the only imports between them.
FRONT_END_USES = {
    "arboids.league.api": {"arboids.league.dashboard"},  # the server serves the dashboard's pages
    "arboids.cli": {"arboids.league.cli", "arboids.league.api"},  # `arboids league`, `arboids serve`
}
# The domain's rules must load in any process, so nothing it reaches may bring these in.
DOMAIN_FORBIDS = {"numba", "torch", "ray", "sqlalchemy", "fastapi"}


def _package_dirs() -> dict[str, Path]:
    with open(ROOT / "pyproject.toml", "rb") as stream:
        dirs = tomllib.load(stream)["tool"]["setuptools"]["package-dir"]
    return {package: ROOT / folder for package, folder in dirs.items()}


def _modules() -> dict[str, Path]:
    """Every module of the package, by dotted name, found through pyproject's package-dir."""
    dirs = _package_dirs()
    found = {}
    for package, folder in dirs.items():
        for path in folder.rglob("*.py"):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            name = ".".join([package, *parts])
            # A folder mapped to a package of its own is that package's, not its parent's.
            if max((p for p in dirs if name == p or name.startswith(p + ".")), key=len) == package:
                found[name] = path
    return found


MODULES = _modules()


def _imports(name: str, path: Path) -> Iterator[str]:
    """Every module `name` imports, at any depth of its code: this package's modules by their
    full name, and any other by its top-level name."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module
            for alias in node.names:
                # `from package import module` imports the module, not only the package.
                yield f"{module}.{alias.name}" if f"{module}.{alias.name}" in MODULES else module


def _graph() -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    """(module -> this package's modules it imports, module -> other top-level names)."""
    inside, outside = {}, {}
    for name, path in MODULES.items():
        inside[name], outside[name] = set(), set()
        for imported in _imports(name, path):
            if imported in MODULES:
                inside[name].add(imported)
            elif imported.partition(".")[0] != "arboids":
                outside[name].add(imported.partition(".")[0])
            else:
                raise AssertionError(f"{name} imports {imported}, which is not a module here")
    return inside, outside


INSIDE, OUTSIDE = _graph()


def _longest(name: str, prefixes) -> str | None:
    matching = [p for p in prefixes if name == p or name.startswith(p + ".")]
    return max(matching, key=len) if matching else None


def _layer(name: str) -> int:
    prefix = _longest(name, [p for _, prefixes, _ in LAYERS for p in prefixes])
    assert prefix is not None, f"{name} is in no layer: add it to LAYERS"
    return next(index for index, (_, prefixes, _) in enumerate(LAYERS) if prefix in prefixes)


def wrong_way_imports(graph: dict[str, set[str]]) -> list[str]:
    front_ends = LAYERS[-1][1]
    wrong = []
    for name, imported in sorted(graph.items()):
        for other in sorted(imported):
            if _layer(other) > _layer(name):
                wrong.append(f"{name} ({LAYERS[_layer(name)][0]}) imports {other} "
                             f"({LAYERS[_layer(other)][0]})")
            elif _layer(name) == _layer(other) == len(LAYERS) - 1:
                mine, theirs = _longest(name, front_ends), _longest(other, front_ends)
                if mine != theirs and theirs not in FRONT_END_USES.get(mine, ()):
                    wrong.append(f"{name} imports {other}, another front end")
    return wrong


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles = []
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(graph)))

    def visit(name: str) -> None:
        index[name] = low[name] = len(index)
        stack.append(name)
        for other in graph[name]:
            if other not in index:
                visit(other)
                low[name] = min(low[name], low[other])
            elif other in stack:
                low[name] = min(low[name], index[other])
        if low[name] == index[name]:
            component = []
            while not component or component[-1] != name:
                component.append(stack.pop())
            if len(component) > 1:
                cycles.append(sorted(component))

    for name in sorted(graph):
        if name not in index:
            visit(name)
    return cycles


def loaded_with(name: str) -> set[str]:
    """This package's modules that importing `name` runs: what it imports, their parent
    packages (run first), and so on."""
    seen, todo = set(), [name]
    while todo:
        current = todo.pop()
        if current in seen:
            continue
        seen.add(current)
        parts = current.split(".")
        todo += [".".join(parts[:depth]) for depth in range(1, len(parts))]
        todo += INSIDE[current]
    return seen


def test_every_module_is_in_a_layer():
    assert len(MODULES) > 50  # the walk found the package
    for name in MODULES:
        _layer(name)


def test_imports_point_down_the_layers():
    wrong = wrong_way_imports(INSIDE)
    assert not wrong, f"{len(wrong)} wrong-way imports:\n" + "\n".join(wrong)


def test_no_module_imports_itself_through_others():
    cycles = import_cycles(INSIDE)
    assert not cycles, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


def test_the_domain_loads_no_engine_database_or_server():
    domain = [name for name in MODULES if name.startswith("arboids.league.domain.")]
    assert domain
    for name in domain:
        heavy = sorted((module, top) for module in loaded_with(name) for top in OUTSIDE[module]
                       if top in DOMAIN_FORBIDS)
        assert not heavy, f"importing {name} loads {heavy}"


def test_a_function_level_import_counts(tmp_path):
    source = tmp_path / "module.py"
    source.write_text("import os\n\n\ndef later():\n    from .cli import app\n    return app\n")
    assert set(_imports("arboids.league.phases", source)) == {"os", "arboids.league.cli"}


def test_a_wrong_way_import_and_a_cycle_are_found():
    graph = {"arboids.envs.core": {"arboids.league.cli"},
             "arboids.league.cli": {"arboids.envs.core"},
             "arboids.league.dashboard.pages": {"arboids.league.api.deps"},
             "arboids.league.api.main": {"arboids.league.dashboard.pages"},
             "arboids.league.api.deps": set()}
    assert wrong_way_imports(graph) == [
        "arboids.envs.core (envs) imports arboids.league.cli (front ends)",
        "arboids.league.dashboard.pages imports arboids.league.api.deps, another front end"]
    assert import_cycles(graph) == [["arboids.envs.core", "arboids.league.cli"]]
