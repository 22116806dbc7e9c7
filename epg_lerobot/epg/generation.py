"""One EPG generation (paper Algorithm 1), top to bottom.

Runs unchanged on one process or several (`ctx.ranks`): rollouts are split over the ranks and shared, each
elite's PPO runs on one rank, and the value net, classifier and child are trained data-parallel.
"""

from dataclasses import dataclass, field

import numpy as np
import torch

from epg_lerobot.epg.context import AdaptContext, GenerationResult
from epg_lerobot.epg.crossover import CrossoverConfig, average_params, distill, train_classifier, trajectory_weights
from epg_lerobot.epg.mutation import annealed_sigma, mutate
from epg_lerobot.epg.ppo import PPOConfig, advantages_for, episodes_to_transitions, fit_value, has_signal, ppo_update
from epg_lerobot.epg.selection import fitness, select_elites

PURPOSE_MUTATION, PURPOSE_ROLLOUT, PURPOSE_PPO, PURPOSE_CROSSOVER, PURPOSE_VALUE, PURPOSE_DAGGER = range(6)


@dataclass
class EPGConfig:
    population: int = 8
    elites: int = 3
    episodes_per_individual: int = 2
    sigma0: float = 0.0005
    sigma_decay: float = 0.95
    lambda0: float = 0.001
    lambda_decay: float = 0.9
    ppo: PPOConfig = field(default_factory=PPOConfig)
    crossover: CrossoverConfig = field(default_factory=CrossoverConfig)

    def validate(self) -> None:
        if self.population < 1 or self.episodes_per_individual < 1:
            raise ValueError("--population and --episodes_per_individual must be >= 1")
        if not 1 <= self.elites <= self.population:
            raise ValueError(f"--elites ({self.elites}) must be between 1 and --population ({self.population})")
        if self.sigma0 < 0 or not 0 < self.sigma_decay <= 1:
            raise ValueError(f"--sigma0 must be >= 0 and --sigma_decay in (0, 1], got {self.sigma0}, {self.sigma_decay}")
        if self.lambda0 < 0 or not 0 < self.lambda_decay <= 1:
            raise ValueError(f"--lambda0 must be >= 0 and --lambda_decay in (0, 1], got {self.lambda0}, {self.lambda_decay}")
        self.ppo.validate()
        self.crossover.validate()

    def lam(self, generation: int) -> float:
        """lambda_g = lambda0 * lambda_decay^g: lean on the demo early, on the shifted scene later (as DAPG)."""
        return self.lambda0 * self.lambda_decay**generation


def epg_generation(ctx: AdaptContext, cfg: EPGConfig, generation: int, mu: torch.Tensor) -> GenerationResult:
    policy, ranks = ctx.policy, ctx.ranks
    # 1. random mutation
    sigma = annealed_sigma(cfg.sigma0, cfg.sigma_decay, generation)
    thetas, _ = mutate(mu, sigma, cfg.population, ctx.generator(generation, PURPOSE_MUTATION))
    # 2. rollouts in the target scene, fitness = mean return
    episodes = ctx.rollout(list(thetas), cfg.episodes_per_individual, generation, 0, PURPOSE_ROLLOUT)
    returns = np.array([ep.ret for ep in episodes]).reshape(cfg.population, cfg.episodes_per_individual)
    fitnesses = fitness(returns)
    # 3. truncation selection
    elites = select_elites(fitnesses, cfg.elites)
    # 4. optimal mutation: PPO on each elite's own episodes, advantages from the shared value baseline
    everything = episodes_to_transitions(episodes, ctx.loaded.batch)
    _, targets = advantages_for(ctx.value_net, everything, cfg.ppo)
    fit_value(ctx.value_net, everything.obs, targets, cfg.ppo, ctx.generator(generation, PURPOSE_VALUE), ranks)
    per_individual = [episodes[i * cfg.episodes_per_individual : (i + 1) * cfg.episodes_per_individual] for i in range(cfg.population)]
    elite_data = [episodes_to_transitions(per_individual[j], ctx.loaded.batch) for j in elites]
    improved = torch.zeros(len(elites), mu.numel(), dtype=mu.dtype)
    for e in ranks.mine(len(elites)):
        j = int(elites[e])
        policy.set_flat_params(thetas[j])
        if has_signal(returns[j]):
            advantages, _ = advantages_for(ctx.value_net, elite_data[e], cfg.ppo)
            ppo_update(policy, elite_data[e], advantages, cfg.ppo, ctx.generator(generation, PURPOSE_PPO, j))
        improved[e] = policy.get_flat_params()
    ranks.sum(improved)  # every elite's row was filled by exactly one rank
    # 5. crossover
    child, learn_steps, info = crossover(ctx, cfg, generation, improved, elite_data, returns[elites])
    info.update({"sigma": sigma, "elites": elites.tolist()})
    return GenerationResult(child, sum(ep.length for ep in episodes) + learn_steps, fitnesses, episodes, info)


def elite_targets(ctx: AdaptContext, elite_params: torch.Tensor, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    """Each elite's action mean and std at every state, (n, B, A) each; each rank computes its share of rows."""
    n_rows = len(next(iter(obs.values())))
    rows = torch.tensor(ctx.ranks.mine(n_rows), dtype=torch.long)
    means = torch.zeros(len(elite_params), n_rows, ctx.policy.config.action_dim)
    stds = torch.zeros_like(means)
    with torch.no_grad():
        for j, params in enumerate(elite_params):
            ctx.policy.set_flat_params(params)
            dist = ctx.policy.distribution({k: v[rows] for k, v in obs.items()})
            means[j, rows], stds[j, rows] = dist.mean, dist.stddev
    return ctx.ranks.sum(means), ctx.ranks.sum(stds)


def crossover(ctx: AdaptContext, cfg: EPGConfig, generation: int, elite_params: torch.Tensor, elite_data: list, elite_returns: np.ndarray):
    """Algorithm 2: classifier, compound expert, child at the elites' average, DAgger-style distillation."""
    policy, ranks, rng = ctx.policy, ctx.ranks, ctx.generator(generation, PURPOSE_CROSSOVER)
    state_key = "observation.state"
    n = len(elite_params)
    weights = trajectory_weights(elite_returns)
    labels, sample_weights = [], []
    for j, data in enumerate(elite_data):
        lengths = np.diff([0, *data.episode_ends])
        labels.append(torch.full((len(data),), j))
        sample_weights.append(torch.from_numpy(np.repeat(weights[j], lengths)).float())
    states = torch.cat([d.obs[state_key] for d in elite_data])
    classifier = train_classifier(states, torch.cat(labels), torch.cat(sample_weights), n, cfg.crossover, rng, ranks)

    child = average_params(elite_params)
    obs = {k: torch.cat([d.obs[k] for d in elite_data]) for k in elite_data[0].obs}
    learn_steps, lam, stats = 0, cfg.lam(generation), {}
    for iteration in range(cfg.crossover.dagger_iterations):
        if cfg.crossover.dagger_episodes:
            child_episodes = ctx.rollout([child], cfg.crossover.dagger_episodes, generation, 10_000 + 100 * iteration, PURPOSE_DAGGER)
            learn_steps += sum(ep.length for ep in child_episodes)
            child_obs = ctx.loaded.batch({k: np.concatenate([ep.observations[k] for ep in child_episodes]) for k in child_episodes[0].observations})
            obs = {k: torch.cat([obs[k], child_obs[k]]) for k in obs}
        with torch.no_grad():
            probs = torch.softmax(classifier(obs[state_key]), dim=-1)
        means, stds = elite_targets(ctx, elite_params, obs)
        policy.set_flat_params(child)
        stats = distill(policy, obs, means, stds, probs, ctx.demo, lam, cfg.crossover, rng, ranks)
        child = policy.get_flat_params()
    return child, learn_steps, {**stats, "lambda": lam}
