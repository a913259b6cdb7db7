"""Playing a pool member: the numpy controller of its policy, or a refusal that names it.

Light on purpose (no Ray, no database): a matrix cell's Ray task builds its players with it, and
the API server plays a watched episode with it in its own process.
"""

from __future__ import annotations

from arboids.envs.rollout import Controller
from arboids.policies.controllers import Member

from ..errors import LeagueError, describe


class UnloadableMember(LeagueError):
    """A member whose controller cannot be built: its snapshot is missing or corrupt."""


def controller(member: Member, side: str) -> Controller:
    """The member's controller. A failure names the member and says why, with the member's name
    for its path on the server: a bad snapshot fails every cell it plays, and a failed job's
    message is public, as is a refused episode."""
    try:
        return member.controller(side)
    except Exception as error:
        if member.path is None:
            raise UnloadableMember(f"member {member.member_id} cannot be built: "
                                   f"{describe(error)}") from error
        reason = describe(error).replace(member.path, str(member.member_id))
        raise UnloadableMember(f"snapshot {member.member_id} cannot be loaded: {reason}") \
            from error
