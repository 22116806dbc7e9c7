"""Optimal mutation (paper section 4.2): PPO on one individual's own rollouts, advantages by GAE.

Shared by EPG (each elite improves on the episodes it collected) and the BC + PPO baseline. Both PPO forms
of the paper are here: the clipped surrogate and the adaptive KL-penalty form of eq. 7.

Episodes end on success (terminated: no bootstrap) or at the horizon (truncated: we bootstrap with the
value of the last observed state, the closest one we have to the unobserved next state).
"""

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor
from torch.distributions import Normal, kl_divergence

from epg_lerobot.distributed import SINGLE, Ranks
from epg_lerobot.envs.rollout import Episode
from epg_lerobot.learning.batches import minibatches, select_rows
from epg_lerobot.learning.configuration_ppo import PPOConfig


@dataclass
class Transitions:
    """Episodes flattened into tensors: normalised observations, actions, rewards, and where episodes end."""

    obs: dict[str, Tensor]
    actions: Tensor
    rewards: Tensor
    episode_ends: list[int]  # exclusive end index of each episode
    terminated: list[bool]

    def __len__(self) -> int:
        return len(self.actions)

    def episode_rows(self, indices: list[int]) -> Tensor:
        """The row indices of episodes `indices`, in that order."""
        starts = [0, *self.episode_ends]
        return torch.cat([torch.arange(starts[e], starts[e + 1]) for e in indices])

    def episodes(self, indices: list[int]) -> "Transitions":
        """The rows of episodes `indices` (in that order), as their own Transitions: already normalised
        frames are sliced, not normalised again."""
        starts = [0, *self.episode_ends]
        rows = self.episode_rows(indices)
        return Transitions(
            obs=select_rows(self.obs, rows),
            actions=self.actions[rows],
            rewards=self.rewards[rows],
            episode_ends=np.cumsum([starts[e + 1] - starts[e] for e in indices]).tolist(),
            terminated=[self.terminated[e] for e in indices],
        )


def episodes_to_transitions(episodes: list[Episode], to_batch) -> Transitions:
    """`to_batch` maps raw env observations to the policy's normalised batch (LoadedPolicy.batch)."""
    obs = {k: np.concatenate([ep.observations[k] for ep in episodes]) for k in episodes[0].observations}
    return Transitions(
        obs=to_batch(obs),
        actions=torch.from_numpy(np.concatenate([ep.actions for ep in episodes])).float(),
        rewards=torch.from_numpy(np.concatenate([ep.rewards for ep in episodes])).float(),
        episode_ends=np.cumsum([ep.length for ep in episodes]).tolist(),
        terminated=[ep.terminated for ep in episodes],
    )


def gae(
    rewards: Tensor, values: Tensor, episode_ends: list[int], terminated: list[bool], gamma: float, lam: float
) -> tuple[Tensor, Tensor]:
    """Generalised advantage estimation per episode; returns (advantages, value targets)."""
    advantages = torch.zeros_like(rewards)
    start = 0
    for end, term in zip(episode_ends, terminated, strict=True):
        next_value = 0.0 if term else float(values[end - 1])
        running = 0.0
        for t in range(end - 1, start - 1, -1):
            delta = rewards[t] + gamma * next_value - values[t]
            running = float(delta) + gamma * lam * running
            advantages[t] = running
            next_value = float(values[t])
        start = end
    return advantages, advantages + values


def fit_value(
    value_net: torch.nn.Module, obs: dict[str, Tensor], targets: Tensor, cfg: PPOConfig, generator: torch.Generator, ranks: Ranks = SINGLE
) -> float:
    """Regress the value baseline on `targets`, data-parallel over `ranks` (each rank holds every row).

    Returns the mean squared error of the last epoch (this rank's rows), for the run's telemetry."""
    optimizer = torch.optim.Adam(value_net.parameters(), lr=cfg.value_lr)
    losses: list[float] = []

    def loss_of(rows: Tensor, n: int) -> Tensor:
        loss = ((value_net(select_rows(obs, rows)) - targets[rows]) ** 2).sum() / n
        losses.append(float(loss.detach()) * n / max(1, len(rows)))
        return loss

    for _ in range(cfg.value_epochs):
        losses.clear()
        for idx in minibatches(len(targets), cfg.minibatch_size, generator):
            ranks.step(value_net, optimizer, idx, lambda rows, n=len(idx): loss_of(rows, n))
    return float(np.mean(losses)) if losses else 0.0


def advantages_for(value_net: torch.nn.Module, data: Transitions, cfg: PPOConfig) -> tuple[Tensor, Tensor]:
    with torch.no_grad():
        values = value_net(data.obs)
    return gae(data.rewards, values, data.episode_ends, data.terminated, cfg.gamma, cfg.gae_lambda)


def value_targets(value_net: torch.nn.Module, data: Transitions, cfg: PPOConfig, ranks: Ranks = SINGLE) -> Tensor:
    """GAE value targets of every row. With several ranks each computes its round-robin share of the
    episodes (value pass and GAE) and the shares are summed: no rank repeats another's work."""
    if ranks.world == 1:
        return advantages_for(value_net, data, cfg)[1]
    mine = ranks.mine(len(data.episode_ends))
    targets = torch.zeros(len(data))
    if mine:
        targets[data.episode_rows(mine)] = advantages_for(value_net, data.episodes(mine), cfg)[1]
    return ranks.sum(targets)


def has_signal(episodes_returns) -> bool:
    """With 0/1 rewards, episodes that all scored the same carry no advantage signal: PPO on them only
    follows the value net's noise (measured on the door: the mean drifts and success falls to 0%)."""
    returns = np.asarray(episodes_returns, dtype=np.float64)
    return len(returns) > 0 and returns.max() > returns.min()


def ppo_update(policy, data: Transitions, advantages: Tensor, cfg: PPOConfig, generator: torch.Generator) -> dict:
    """Improve `policy` (an EPGGaussianPolicy holding the individual's parameters) in place."""
    with torch.no_grad():
        old_dist = policy.distribution(data.obs)
        old_logp = old_dist.log_prob(data.actions).sum(-1)
    adv = advantages
    if cfg.normalize_advantages and len(advantages) > 1:
        adv = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
    optimizer = torch.optim.Adam(policy.parameters(), lr=cfg.lr)
    beta, approx_kl = cfg.kl_beta0, 0.0
    stop = False
    for epoch in range(cfg.epochs):  # noqa: B007  (read after the loop)
        for idx in minibatches(len(data), cfg.minibatch_size, generator):
            dist = policy.distribution(select_rows(data.obs, idx))
            old = Normal(old_dist.mean[idx], old_dist.stddev[idx])
            if kl_divergence(old, dist).sum(-1).mean().item() > 1.5 * cfg.kl_target:
                stop = True  # a narrow BC Gaussian turns small mean shifts into large KLs: stop before it is ruined
                break
            ratio = (dist.log_prob(data.actions[idx]).sum(-1) - old_logp[idx]).exp()
            if cfg.form == "clip":
                surrogate = torch.min(ratio * adv[idx], ratio.clamp(1 - cfg.clip, 1 + cfg.clip) * adv[idx])
                loss = -surrogate.mean()
            else:
                loss = -(ratio * adv[idx]).mean() + beta * kl_divergence(old, dist).sum(-1).mean()
            optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), cfg.max_grad_norm)
            optimizer.step()
        with torch.no_grad():
            approx_kl = float(kl_divergence(old_dist, policy.distribution(data.obs)).sum(-1).mean())
        if stop or approx_kl > 1.5 * cfg.kl_target:
            break
        if cfg.form == "kl":
            beta = beta * 2 if approx_kl > 1.5 * cfg.kl_target else beta / 2 if approx_kl < cfg.kl_target / 1.5 else beta
    return {"approx_kl": approx_kl, "ppo_epochs": epoch + 1}
