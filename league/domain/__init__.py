"""Pure league rules: opponent sampling, ensembles, ratings. No database, no web framework."""
