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


def centered_ranks(values: np.ndarray, ties: str = "ordinal") -> np.ndarray:
    """Ranks scaled to [-0.5, 0.5]: invariant to the scale of returns and robust to outliers (ES's fitness
    shaping). ties="ordinal" breaks ties by order (as Salimans et al.); "average" gives tied individuals
    their average rank, so equal fitness (common with 0/1 rewards on a few episodes) weighs alike."""
    from scipy.stats import rankdata

    ranks = rankdata(np.asarray(values, dtype=np.float64), method=ties) - 1
    return ranks / max(1, len(ranks) - 1) - 0.5
