"""Names and bounds that the league's config, its jobs and its ensembles all check.

Names become directory names and URL parts: lower case, digits, '_' and '-', no separators or
dots. The league's counts are stored in 32-bit integer columns (PostgreSQL's INTEGER).
"""

NAME_PATTERN = r"^[a-z0-9][a-z0-9_-]{0,63}$"
MAX_ENV_STEPS = 1_000_000_000
MAX_EPISODES = 1_000_000
