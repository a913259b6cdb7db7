"""Evaluating one member against the pool or an ensemble, from stored evaluation matches; or a
defender against one scripted attacker, played on the league's evaluation seeds."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Annotated

from arboids.envs.rollout import count_outcomes, play
from arboids.envs.scripted import SCRIPTED
from arboids.policies.controllers import Member
from pydantic import AfterValidator, Field, WithJsonSchema

from arboids.stats import OutcomeCounts

from ..domain.ensembles import (
    Ensemble,
    EnsembleReport,
    OverfittingReport,
    ensemble_report,
    overfitting_report,
    split_by_age,
)
from ..domain.jobs import (
    AGAINST_HELP,
    MAX_AGAINST_CHARS,
    SCRIPTED_SEPARATOR,
    SPEC_VALUE,
    Evaluate,
    names_scripted,
)
from ..domain.limits import NAME_PATTERN
from ..errors import LeagueError, NotFound
from ..storage.models import PoolMember
from ..storage.repository import CellTotals
from . import Progress
from .ensembles import get_ensemble, list_ensembles
from .leagues import LeagueHandle
from .matrix import matrix, play_matrix
from .players import controller
from .pool import get_member, player, pool

SCRIPTED_ATTACKERS = tuple(kind for kind, policy in SCRIPTED.items() if policy.side == "attacker")


def _against_pattern() -> str:
    """`against` as a person may send it: a name, or a scripted attacker's spec with its own
    parameter names, each at most once as many as it has, so that the OpenAPI document lists
    every kind and parameter the evaluation takes."""
    specs = []
    for kind in SCRIPTED_ATTACKERS:
        names = list(SCRIPTED[kind].params)
        item = rf"(?:{'|'.join(names)})={SPEC_VALUE}"
        more = rf"(?:,{item}){{0,{len(names) - 1}}}" if len(names) > 1 else ""
        specs.append(rf"{kind}{SCRIPTED_SEPARATOR}(?:{item}{more})?" if names
                     else rf"{kind}{SCRIPTED_SEPARATOR}")
    return rf"^(?:{NAME_PATTERN[1:-1]}|{'|'.join(specs)})$"


def scripted_attacker(spec: str) -> Member:
    """The scripted attacker `spec` writes (KIND or KIND:NAME=VALUE,NAME=LOW..HIGH), as a player
    named by `spec` (less a bare trailing ':'); ValueError says what is wrong, as for a league
    config's zoo entry."""
    kind = spec.partition(SCRIPTED_SEPARATOR)[0]
    if kind not in SCRIPTED_ATTACKERS:
        raise ValueError(f"{kind!r} is not a scripted attacker; expected one of "
                         f"{', '.join(SCRIPTED_ATTACKERS)}")
    return Member.named(spec.removesuffix(SCRIPTED_SEPARATOR), "attacker")  # "weave:" is weave


AGAINST_EXACT = _against_pattern()


def _checked_against(value: str) -> str:
    """`value` if it fits `AGAINST_EXACT`, else ValueError saying what to write instead."""
    if re.fullmatch(AGAINST_EXACT, value):
        if names_scripted(value):
            scripted_attacker(value)  # a range's low <= high, which no pattern can say
        return value
    if names_scripted(value):
        scripted_attacker(value)  # names the unknown kind or parameter, if that is what it is
        raise ValueError(f"{value!r}: write a scripted attacker as KIND:NAME=VALUE,NAME=LOW..HIGH "
                         f"with plain decimal numbers (e.g. orbit:radius=22,cone=0.5..0.9)")
    raise ValueError(f"{value!r} is not \"pool\", an ensemble name (lower-case letters, digits, "
                     f"'_' and '-', at most 64) or a scripted attacker (KIND:NAME=VALUE,...)")


class EvaluateRequest(Evaluate):
    """An evaluation as a person asks for it (the CLI, the API): a scripted attacker's kind and
    parameters are checked as soon as it is asked for. The OpenAPI pattern states the rule the
    validator checks, with every kind and parameter it takes, so that a client can know it; the
    validator's messages say what is wrong where a pattern could only say that it is."""

    against: Annotated[str, Field(max_length=MAX_AGAINST_CHARS), AfterValidator(_checked_against),
                       WithJsonSchema({"type": "string", "pattern": AGAINST_EXACT,
                                       "maxLength": MAX_AGAINST_CHARS})] = Field(
        "pool", description=AGAINST_HELP, examples=["pool", "weave", "orbit:radius=22,cone=0.9"])


@dataclass(frozen=True)
class PlayedCell:
    """Episodes played for one report and stored nowhere, read as a stored cell is read."""

    counts: OutcomeCounts

    @property
    def episodes(self) -> int:
        return self.counts.episodes

    @property
    def successes(self) -> int:
        return self.counts.successes


@dataclass(frozen=True)
class Evaluation:
    """A member's results against a set of opponents, from stored evaluation matches (or, against
    a scripted attacker, from episodes played for it alone)."""

    member: str
    side: str
    against: str  # "pool", an ensemble name or a scripted attacker's spec
    # opponent name -> totals (the member's view is counts)
    opponents: dict[str, CellTotals | PlayedCell]
    ensemble: EnsembleReport | None
    overfitting: OverfittingReport | None
    scripted: bool = False  # one scripted attacker: nothing was stored, nothing to re-rate


def scripted_opponent(league: LeagueHandle, against: str) -> Member | None:
    """The scripted attacker an evaluation `against` names, or None for the pool or an ensemble.

    A bare name is the league's ensemble where it has one by that name (as before scripted
    attackers could be named), else a scripted attacker kind; `KIND:` is always the scripted
    attacker. A name that is neither is NotFound.
    """
    if against == "pool":
        return None
    if not names_scripted(against):
        if against in list_ensembles(league):
            return None
        if against not in SCRIPTED_ATTACKERS:
            raise NotFound(f"league {league.name!r} has no ensemble {against!r}, and no scripted "
                           f"attacker is called so ({', '.join(SCRIPTED_ATTACKERS)})")
    try:
        return scripted_attacker(against)
    except ValueError as error:
        raise LeagueError(str(error)) from None


def check_evaluation(league: LeagueHandle, member_name: str, against: str) -> None:
    """Refuse what `evaluate` would refuse for the names alone, before any work."""
    member = get_member(league, member_name)
    if scripted_opponent(league, against) is not None:
        _scripted_defender(member, against)
    elif against != "pool":
        get_ensemble(league, against)


def evaluate(league: LeagueHandle, member_name: str, against: str = "pool",
             progress: Progress | None = None) -> Evaluation:
    """Play what is missing of `member` vs the pool (or an ensemble), then report
    (`evaluation_report`); against a scripted attacker, `evaluate_scripted`."""
    attacker = scripted_opponent(league, against)
    if attacker is not None:
        return evaluate_scripted(league, member_name, attacker, progress)
    member, _, opponents = _evaluation_opponents(league, member_name, against)
    if member.side == "defender":
        play_matrix(league, defenders=[member.name], attackers=opponents, progress=progress)
    else:
        play_matrix(league, defenders=opponents, attackers=[member.name], progress=progress)
    return evaluation_report(league, member_name, against)


def evaluation_report(league: LeagueHandle, member_name: str,
                      against: str = "pool") -> Evaluation:
    """`member` vs the pool (or an ensemble) from the stored matches alone; refused while a
    cell is missing.

    Against an ensemble (defenders only): success vs each member, the mixture and the worst
    member. A trained defender against the pool also gets the overfitting report: attackers
    that were in the pool before it (trained against), APF, and those added after (held out).
    """
    member, mix, opponents = _evaluation_opponents(league, member_name, against)
    current = matrix(league)
    by_name = {m.name: m for m in current.defenders + current.attackers}
    results = {name: (current.cell(member, by_name[name]) if member.side == "defender"
                      else current.cell(by_name[name], member)) for name in opponents}
    missing = [name for name, cell in results.items() if cell is None]
    if missing:
        raise LeagueError(f"{member.name} has not played {', '.join(missing)} yet: evaluate it "
                          f"against {against}")
    counts = {name: cell.counts for name, cell in results.items()}
    report = ensemble_report(counts, mix) if mix else None
    overfit = None
    if mix is None and member.side == "defender" and member.phase is not None:
        trained, held_out = split_by_age({n: by_name[n].id for n in opponents}, member.id)
        overfit = overfitting_report(counts, trained, held_out)
    return Evaluation(member.name, member.side, against, results, report, overfit)


def _evaluation_opponents(league: LeagueHandle, member_name: str,
                          against: str) -> tuple[PoolMember, Ensemble | None, list[str]]:
    """(the member, the ensemble or None for the pool, the names of its opponents)."""
    member = get_member(league, member_name)
    mix = None if against == "pool" else get_ensemble(league, against)
    if mix is not None and member.side != "defender":
        raise LeagueError(f"ensembles are attackers: evaluate a defender against {against!r}, "
                          f"not the attacker {member_name!r}")
    opponent_side = "attacker" if member.side == "defender" else "defender"
    opponents = list(mix.members) if mix else [m.name for m in pool(league, opponent_side)]
    return member, mix, opponents


def evaluate_scripted(league: LeagueHandle, member_name: str, attacker: Member,
                      progress: Progress | None = None) -> Evaluation:
    """Defender `member` against one scripted attacker on the league's evaluation seeds.

    It plays the episodes that every snapshot plays against APF and the gauntlet
    (`evaluation.snapshot_episodes` from `evaluation.seed`, `curves.evaluate_learner`), so the
    result reads beside evaluations.csv. The episodes run here, in one process, and are stored
    nowhere: the attacker is no pool member, so neither the matrix nor the ratings change.
    """
    member = _scripted_defender(get_member(league, member_name), attacker.member_id)
    settings = league.config.evaluation
    episodes, done = settings.snapshot_episodes, 0
    label = f"{member.name} vs {attacker.member_id}"

    def played(size: int) -> None:
        nonlocal done
        done += size
        # Below 100% until the result is in, so that a worker's log prints the result line.
        if progress is not None and done < episodes:
            progress(min(done / episodes, 0.99), f"{label}: {done} of {episodes} episodes")

    codes = play(league.config.env, controller(player(league, member), "defender"),
                 controller(attacker, "attacker"), episodes, settings.seed, settings.batch,
                 on_progress=played)
    counts = count_outcomes(codes)
    if progress is not None:
        progress(1.0, f"{label}: {counts.success_rate:.0%} of {counts.episodes} (capture "
                      f"{counts.capture}, timeout {counts.timeout})")
    return Evaluation(member.name, member.side, attacker.member_id,
                      {attacker.member_id: PlayedCell(counts)}, None, None, scripted=True)


def _scripted_defender(member: PoolMember, against: str) -> PoolMember:
    if member.side != "defender":
        raise LeagueError(f"a scripted attacker plays defenders: evaluate a defender against "
                          f"{against!r}, not the attacker {member.name!r}")
    return member
