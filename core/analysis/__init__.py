"""Analyses of rollouts that the optimization loop does not need (energy audit)."""
