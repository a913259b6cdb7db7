"""arboids-league: ARBoids defenders trained in an adversarial RLlib league."""
