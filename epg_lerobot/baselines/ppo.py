"""BC + PPO: the paper's "BC + DPPO" baseline, one PPO iteration per generation from the BC policy.

DPPO (Heess et al. 2017) averages the gradients of several workers; on one process that is PPO on the
workers' pooled batch, which is what this does: `--ppo.episodes` episodes of the current policy per iteration
(the same env-step budget as an EPG generation's population rollouts).
"""

import numpy as np
import torch

from epg_lerobot.baselines.configuration_bc_ppo import BCPPOConfig
from epg_lerobot.learning.algorithm import Algorithm
from epg_lerobot.learning.context import AdaptContext, GenerationResult
from epg_lerobot.learning.ppo import advantages_for, episodes_to_transitions, fit_value, has_signal, ppo_update, value_targets
from epg_lerobot.seeds import Purpose


class BCPPO(Algorithm):
    """--algo ppo; one policy, so the episode it logs as "best" is its best-returning one."""

    def __init__(self, cfg: BCPPOConfig) -> None:
        self.cfg = cfg

    def generation(self, generation: int, mu: torch.Tensor) -> GenerationResult:
        return ppo_generation(self.ctx, self.cfg, generation, mu)

    def elites(self, result: GenerationResult) -> list[bool]:
        best = int(np.argmax([ep.ret for ep in result.episodes]))
        return [k == best for k in range(len(result.episodes))]


def ppo_generation(ctx: AdaptContext, cfg: BCPPOConfig, generation: int, mu: torch.Tensor) -> GenerationResult:
    seeds = ctx.training_seeds(generation, Purpose.ROLLOUT, cfg.episodes)
    rollouts = ctx.rollout([mu], [seeds], generation, Purpose.ROLLOUT)
    rng = ctx.generator(generation, Purpose.PPO)
    data = episodes_to_transitions(rollouts, ctx.loaded.batch)
    returns = np.array([ep.ret for ep in rollouts])
    ctx.policy.set_flat_params(mu)
    info = {"ppo_ran": False}
    with ctx.training():
        targets = value_targets(ctx.value_net, data, cfg, ctx.ranks)
        fit_value(ctx.value_net, data.obs, targets, cfg, rng, ctx.ranks)
        if has_signal(returns):
            advantages, _ = advantages_for(ctx.value_net, data, cfg)
            info = {"ppo_ran": True, **ppo_update(ctx.policy, data, advantages, cfg, rng)}
    return GenerationResult(ctx.policy.get_flat_params(), int(sum(ep.length for ep in rollouts)), returns, rollouts, info)
