"""Evolution strategies (Salimans et al. 2017) from the BC policy: antithetic Gaussian perturbations of a
fixed scale, centred-rank fitness shaping, and a plain gradient step on the mean.

The scale stays fixed, as in Salimans et al.: the step on the mean is lr / sigma times a unit-scale sum, so
an annealed sigma grows the step without bound (measured on Swimmer with EPG's 0.95 per-generation decay:
sigma reached 1e-7 after 250 generations, the return peaked at 135 and ended at -5)."""

import numpy as np
import torch

from epg_lerobot.baselines.configuration_es import ESConfig
from epg_lerobot.learning.algorithm import Algorithm, episodes_of
from epg_lerobot.learning.context import AdaptContext, GenerationResult
from epg_lerobot.learning.fitness_shaping import centered_ranks
from epg_lerobot.seeds import Purpose


class ES(Algorithm):
    """--algo es; the episodes it logs as "best" are its fittest individual's."""

    def __init__(self, cfg: ESConfig) -> None:
        self.cfg = cfg

    def generation(self, generation: int, mu: torch.Tensor) -> GenerationResult:
        return es_generation(self.ctx, self.cfg, generation, mu)

    def elites(self, result: GenerationResult) -> list[bool]:
        return episodes_of(result, [np.argmax(result.fitness)])


def es_generation(ctx: AdaptContext, cfg: ESConfig, generation: int, mu: torch.Tensor) -> GenerationResult:
    population, episodes_each, sigma = cfg.population, cfg.episodes_per_individual, cfg.sigma
    half = torch.randn((population // 2, mu.numel()), generator=ctx.generator(generation, Purpose.ES_NOISE))
    eps = torch.cat([half, -half])
    seeds = ctx.training_seeds(generation, Purpose.ES_ROLLOUT, population * episodes_each)
    rollouts = ctx.rollout(
        list(mu[None] + sigma * eps),
        [seeds[i * episodes_each : (i + 1) * episodes_each] for i in range(population)],
        generation,
        Purpose.ES_ROLLOUT,
    )
    fitness = np.array([ep.ret for ep in rollouts]).reshape(population, episodes_each).mean(axis=1)
    return GenerationResult(
        es_step(mu, eps, fitness, cfg.lr, sigma), int(sum(ep.length for ep in rollouts)), fitness, rollouts, {"sigma": sigma}
    )


def es_step(mu: torch.Tensor, eps: torch.Tensor, fitness: np.ndarray, lr: float, sigma: float) -> torch.Tensor:
    """mu + lr / (N sigma) sum_i w_i eps_i, w = centred ranks of the fitness: a step up the smoothed fitness."""
    if sigma <= 0:
        return mu.clone()
    weights = torch.from_numpy(centered_ranks(fitness)).to(mu.dtype)
    return mu + lr / (len(eps) * sigma) * (weights[:, None] * eps).sum(0)
