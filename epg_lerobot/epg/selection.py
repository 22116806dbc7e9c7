"""Fitness and truncation selection (paper section 4.1)."""

import numpy as np


def fitness(returns: np.ndarray) -> np.ndarray:
    """f_i = mean_k R_ik for returns of shape (population, episodes)."""
    return np.asarray(returns, dtype=np.float64).mean(axis=1)


def select_elites(fitnesses: np.ndarray, n_elites: int) -> np.ndarray:
    """Indices of the n best individuals, best first; ties go to the lower index (a stable order)."""
    if not 1 <= n_elites <= len(fitnesses):
        raise ValueError(f"n_elites must be in [1, {len(fitnesses)}], got {n_elites}")
    return np.argsort(-np.asarray(fitnesses), kind="stable")[:n_elites]
