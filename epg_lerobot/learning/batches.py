"""Minibatches of batched dicts (observation key -> tensor), shared by PPO, the value fit and the crossover."""

from collections.abc import Iterator

import torch
from torch import Tensor


def minibatches(n: int, size: int, generator: torch.Generator) -> Iterator[Tensor]:
    """Row indices of one shuffled pass over n rows, `size` at a time (the last may be smaller)."""
    order = torch.randperm(n, generator=generator)
    for i in range(0, n, size):
        yield order[i : i + size]


def select_rows(batch: dict[str, Tensor], rows: Tensor) -> dict[str, Tensor]:
    return {k: v[rows] for k, v in batch.items()}
