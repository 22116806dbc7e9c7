"""BC + PPO: the paper's "BC + DPPO" baseline, one PPO iteration per generation from the BC policy.

DPPO (Heess et al. 2017) averages the gradients of several workers; on one process that is PPO on the
workers' pooled batch, which is what this does: `episodes` episodes of the current policy per iteration
(the same env-step budget as an EPG generation's population rollouts).
"""

import numpy as np
import torch

from epg_lerobot.learning.configuration_ppo import PPOConfig
from epg_lerobot.learning.context import AdaptContext, GenerationResult
from epg_lerobot.learning.ppo import advantages_for, episodes_to_transitions, fit_value, has_signal, ppo_update, value_targets
from epg_lerobot.seeds import Purpose


def ppo_generation(ctx: AdaptContext, cfg: PPOConfig, episodes: int, generation: int, mu: torch.Tensor) -> GenerationResult:
    rollouts = ctx.rollout([mu], [ctx.training_seeds(generation, Purpose.ROLLOUT, episodes)], generation, Purpose.ROLLOUT)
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
