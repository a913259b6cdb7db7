"""`controller_for`: the one way to turn a pool member into a numpy controller; `Member`: what
a task needs to know of a member to play it, and `Member.named`: the member a name given by a
user stands for ('boids', 'weave:amplitude=0.9', `pretrained:NAME` or a directory).

Scripted kinds (`arboids.envs.scripted`) are built from their parameters; learned kinds are
loaded from their snapshot or checkpoint directory (weights_only). torch and RLlib are imported
only for learned kinds: they take seconds to load, and a Ray task that plays scripted members
never needs them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from arboids.envs.rollout import Controller
from arboids.envs.scripted import SCRIPTED, ScriptedController, parse_spec

PRETRAINED = "pretrained:"  # a policy shipped with the package: pretrained:NAME


def shipped_policy(name: str) -> Path:
    """The directory of the policy shipped as `pretrained:NAME`, wherever the package is
    installed (its files are package data of arboids.policies)."""
    return Path(str(resources.files("arboids.policies").joinpath("pretrained", name)))


def policy_directory(source: str) -> Path:
    """The directory a learned policy's name stands for: the shipped one for `pretrained:NAME`,
    else the path itself (a snapshot, checkpoint or run directory)."""
    if source.startswith(PRETRAINED):
        return shipped_policy(source.removeprefix(PRETRAINED))
    return Path(source).expanduser()


def controller_for(kind: str, path: str | Path | None = None, *, side: str | None = None,
                   params: Mapping[str, object] | None = None) -> Controller:
    """The controller of a member of `kind`, checked to play `side` when that is given."""
    if side not in (None, "defender", "attacker"):
        raise ValueError(f"side must be 'defender' or 'attacker', got {side!r}")
    if kind in SCRIPTED:
        controller = ScriptedController(kind, params)
        found = controller.side
    else:
        from .kinds import SIDES, check_kind
        from .snapshot import load_controller, read_meta, resolve_snapshot

        check_kind(kind)
        if params:
            raise ValueError(f"policy kind {kind!r} is learned and takes no parameters")
        if path is None:
            raise ValueError(f"policy kind {kind!r} is learned and needs a snapshot directory")
        found = SIDES[kind]
        stored = read_meta(resolve_snapshot(Path(path), found))["kind"]
        if stored != kind:
            raise ValueError(f"{path} holds a {stored!r} policy, not {kind!r}")
        controller = load_controller(Path(path), found)
    if side is not None and found != side:
        raise ValueError(f"kind {kind!r} plays the {found} side, not the {side} side")
    return controller


@dataclass(frozen=True)
class Member:
    """A pool member as a player: its id, its kind, and where its snapshot lies (learned kinds,
    an absolute path, so that a Ray task on any node finds it) or its parameters (scripted)."""

    member_id: Any  # a name, or an index in benchmarks
    kind: str
    path: str | None = None
    params: Mapping[str, Any] | None = None

    def controller(self, side: str) -> Controller:
        return controller_for(self.kind, self.path, side=side, params=self.params)

    def as_dict(self) -> dict[str, Any]:
        """The JSON form an env runner's config carries (`from_dict` reads it back)."""
        return {"name": self.member_id, "kind": self.kind, "path": self.path,
                "params": dict(self.params or {})}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Member:
        return cls(data["name"], data["kind"], data.get("path"), data.get("params"))

    @classmethod
    def named(cls, source: str, side: str) -> Member:
        """The member `source` stands for, as `side`'s player, with `source` as its id: a scripted
        kind with any parameters ('apf', 'weave:amplitude=0.9,wavelength=8..12'), or a learned
        policy by its directory (`policy_directory`), of the kind its `side` snapshot's meta.json
        names. Nothing is loaded: `controller(side)` checks the side and loads the weights.

        Raises ValueError for bad parameters, FileNotFoundError where no snapshot is found."""
        if source.partition(":")[0] in SCRIPTED:
            kind, params = parse_spec(source)
            return cls(source, kind, params=params)
        from .snapshot import read_meta, resolve_snapshot

        directory = resolve_snapshot(policy_directory(source), side)
        return cls(source, read_meta(directory)["kind"], str(directory.resolve()))
