"""Fitness shaping by centred ranks, shared by ES's step and EPG's crossover weights."""

import numpy as np


def centered_ranks(values: np.ndarray, ties: str = "ordinal") -> np.ndarray:
    """Ranks scaled to [-0.5, 0.5]: invariant to the scale of returns and robust to outliers (ES's fitness
    shaping). ties="ordinal" breaks ties by order (as Salimans et al.); "average" gives tied individuals
    their average rank, so equal fitness (common with 0/1 rewards on a few episodes) weighs alike."""
    from scipy.stats import rankdata

    ranks = rankdata(np.asarray(values, dtype=np.float64), method=ties) - 1
    return ranks / max(1, len(ranks) - 1) - 0.5
