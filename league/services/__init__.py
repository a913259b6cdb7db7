"""League operations shared by the CLI, the HTTP API and the job worker, one module per concern.

Every function here owns its transactions: a command or a route calls one function and never
commits itself. A league is a directory `<root>/<name>/` holding `league.yaml` (its validated
config), `snapshots/<member>/` (frozen policies) and `jobs/<id>.log`, plus a database (the
SQLite file `league.db` there unless the config names another URL).

Crash safety: a league's rows are committed before its league.yaml is written (a league is
listed only once complete), snapshot files are complete before their row is committed (a
directory is staged under a hidden name and moved into place), matches are committed one per
cell as results arrive, and `pool.sweep_orphans` removes what an interrupted writer left behind.
One process writes a league at a time (`jobs.writing`, `lock.league_lock`).
"""

from collections.abc import Callable

Progress = Callable[[float, str], None]  # (fraction done in [0, 1], what is happening)
