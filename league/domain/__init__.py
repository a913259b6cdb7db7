"""Pure league rules: opponent sampling, ensembles, ratings, evaluation rounds. No database, no
web framework."""
