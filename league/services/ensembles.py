"""Named attacker ensembles: mixtures of pool members with weights."""

from __future__ import annotations

from collections.abc import Mapping

from ..domain.ensembles import Ensemble
from ..errors import InvalidLeague, LeagueError, NotFound
from ..storage import repository
from .leagues import LeagueHandle, check_name


def create_ensemble(league: LeagueHandle, name: str, weights: Mapping[str, float]) -> Ensemble:
    """Store a named mixture of attacker members (weights > 0, normalised to sum to 1)."""
    check_name(name, "ensemble name")
    if any(not weight > 0 for weight in weights.values()):
        raise LeagueError(f"ensemble weights must be > 0, got {dict(weights)}")
    try:
        mix = Ensemble.from_weights(name, weights)
    except ValueError as error:
        raise LeagueError(str(error)) from error
    with (repository.refuse_taken(f"league {league.name!r} already has an ensemble {name!r}"),
          league.sessions.begin() as session):
        ids = {}
        for member_name in mix.members:
            member = repository.get_member(session=session, league_id=league.league_id,
                                           name=member_name)
            if member is None:  # 404, as for evaluating a member the pool lacks
                raise NotFound(f"league {league.name!r} has no member {member_name!r}")
            if member.side != "attacker":
                raise LeagueError(f"ensemble members must be attackers; {member_name!r} is a "
                                  f"{member.side}")
            ids[member.id] = mix.mixture()[member_name]
        repository.create_ensemble(session=session, league_id=league.league_id, name=name,
                                   weights=ids)
    return mix


def get_ensemble(league: LeagueHandle, name: str) -> Ensemble:
    with league.sessions() as session:
        row = repository.get_ensemble(session=session, league_id=league.league_id, name=name)
        if row is None:
            raise NotFound(f"league {league.name!r} has no ensemble {name!r}")
        names = {m.id: m.name for m in repository.list_members(session=session,
                                                               league_id=league.league_id)}
        weights = {names[e.member_id]: e.weight for e in row.members}
    try:
        return Ensemble.from_weights(name, weights)
    except ValueError as error:  # a row edited by hand: a bad name or weights
        raise InvalidLeague(f"league {league.name!r}: its ensemble {name!r} is not valid "
                            f"({error})") from None


def list_ensembles(league: LeagueHandle) -> list[str]:
    with league.sessions() as session:
        return [e.name for e in repository.list_ensembles(session=session,
                                                          league_id=league.league_id)]
