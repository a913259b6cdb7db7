"""The league: phases, opponent pool, ensembles, ratings, storage and the service layer."""
