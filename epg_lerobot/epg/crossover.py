"""Crossover (paper section 4.3, Algorithm 2): distil the elites into one child policy.

1. An elite classifier pi_c(j | s) is trained by weighted maximum likelihood (eq. 9) on the states each
   elite visited, each trajectory weighted by its normalised return.
2. The compound expert acts at s by picking elite j ~ pi_c(. | s) and acting with it: a mixture of Gaussians.
3. The child starts at the average of the elites' parameter vectors and is trained DAgger-style on the
   aggregated states (the elites' and its own) to minimise  KL[pi_theta || pi_exp] - lambda E_demo log pi_theta.

The KL to a mixture has no closed form. We minimise the upper bound that convexity of the KL in its second
argument gives:  KL[p || sum_j c_j q_j] <= sum_j c_j KL[p || q_j],  each term a closed-form Gaussian KL,
c_j = pi_c(j | s). It is exact when the classifier is certain, deterministic (no sampling noise), and its
gradient pulls the child towards the elites the classifier trusts at s.
"""

import numpy as np
import torch
from torch import Tensor, nn
from torch.distributions import Normal, kl_divergence

from epg_lerobot.distributed import SINGLE, Ranks
from epg_lerobot.epg.configuration_epg import CrossoverConfig
from epg_lerobot.learning.batches import minibatches, select_rows
from epg_lerobot.learning.fitness_shaping import centered_ranks


def trajectory_weights(returns: np.ndarray) -> np.ndarray:
    """w = (R_jk - min_k R_j) / (max_k R_j - min_k R_j) per elite j; all-equal returns weigh 1 (equally informative)."""
    returns = np.asarray(returns, dtype=np.float64)
    low, high = returns.min(axis=1, keepdims=True), returns.max(axis=1, keepdims=True)
    span = high - low
    return np.where(span > 0, (returns - low) / np.where(span > 0, span, 1.0), 1.0)


class EliteClassifier(nn.Module):
    """pi_c(j | s) on the hand state: where the elites' trajectories differ in this task."""

    def __init__(self, state_dim: int, n_elites: int, hidden: int) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Linear(state_dim, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh(), nn.Linear(hidden, n_elites))

    def forward(self, states: Tensor) -> Tensor:
        return self.net(states)  # logits


def train_classifier(
    states: Tensor, labels: Tensor, weights: Tensor, n_elites: int, cfg: CrossoverConfig, generator: torch.Generator, ranks: Ranks = SINGLE
) -> EliteClassifier:
    """Weighted maximum likelihood (eq. 9): maximise sum_j sum_k w_jk sum_{s in tau_jk} log pi_c(j | s).

    Initialised from `generator`, so every rank starts from the same classifier; trained data-parallel.
    """
    with torch.random.fork_rng():
        torch.manual_seed(int(torch.randint(2**31, (1,), generator=generator)))
        classifier = EliteClassifier(states.shape[1], n_elites, cfg.classifier_hidden)
    optimizer = torch.optim.Adam(classifier.parameters(), lr=cfg.classifier_lr)

    def weighted_nll(rows: Tensor, idx: Tensor) -> Tensor:
        nll = nn.functional.cross_entropy(classifier(states[rows]), labels[rows], reduction="none")
        return (weights[rows] * nll).sum() / weights[idx].sum().clamp_min(1e-8)

    for _ in range(cfg.classifier_steps):
        idx = torch.randint(0, len(states), (min(len(states), cfg.minibatch_size * 2),), generator=generator)
        ranks.step(classifier, optimizer, idx, lambda rows, idx=idx: weighted_nll(rows, idx))
    return classifier.eval()


def average_params(elite_params: Tensor) -> Tensor:
    """The child's initialisation: the mean of the elites' flat parameter vectors, (n, dim) -> (dim,)."""
    return elite_params.mean(dim=0)


def mixture_kl_bound(child: Normal, elites_mean: Tensor, elites_std: Tensor, probs: Tensor) -> Tensor:
    """sum_j c_j(s) KL[child(.|s) || elite_j(.|s)] per state: the upper bound on KL to the compound expert.

    child: batch (B, A); elites_mean/std: (n, B, A); probs: (B, n).
    """
    per_elite = kl_divergence(Normal(child.mean[None], child.stddev[None]), Normal(elites_mean, elites_std)).sum(-1)
    return (probs.T * per_elite).sum(0)


def distill(
    child,
    obs: dict[str, Tensor],
    elites_mean: Tensor,
    elites_std: Tensor,
    probs: Tensor,
    demo: dict[str, Tensor] | None,
    lam: float,
    cfg: CrossoverConfig,
    generator: torch.Generator,
    ranks: Ranks = SINGLE,
) -> dict:
    """Minimise E_s[sum_j c_j KL(child || elite_j)] - lam * E_demo[log child(a | s)] (eq. 10) in place.

    Data-parallel over `ranks`: each sums the KL bound and the demo NLL over its rows of the global
    minibatches. lam = 0 ignores the demo entirely (the state-space experiments); `demo` may then be None.
    """
    optimizer = torch.optim.Adam(child.parameters(), lr=cfg.distill_lr)
    use_demo = lam > 0 and demo is not None
    last = {"kl": torch.tensor(0.0), "bc": torch.tensor(0.0)}

    def loss_of(rows: Tensor, batch_size: int, demo_idx: Tensor | None) -> Tensor:
        dist = child.distribution(select_rows(obs, rows))
        last["kl"] = mixture_kl_bound(dist, elites_mean[:, rows], elites_std[:, rows], probs[rows]).sum() / batch_size
        loss = last["kl"]
        if demo_idx is not None:
            demo_batch = select_rows(demo, demo_idx[ranks.rank :: ranks.world])
            last["bc"] = -child.distribution(demo_batch).log_prob(demo_batch["action"]).sum() / len(demo_idx)
            loss = loss + lam * last["bc"]
        return loss

    batches = iter(())
    for _ in range(cfg.distill_steps):
        idx = next(batches, None)
        if idx is None:
            batches = iter(minibatches(len(probs), cfg.minibatch_size, generator))
            idx = next(batches)
        demo_idx = torch.randint(0, len(demo["action"]), (cfg.minibatch_size,), generator=generator) if use_demo else None
        ranks.step(child, optimizer, idx, lambda rows, n=len(idx), d=demo_idx: loss_of(rows, n, d))
    kl, bc = ranks.sum(torch.stack([last["kl"], last["bc"]]).detach())
    return {"distill_kl": float(kl), "demo_nll": float(bc)}


def recombine(mu: Tensor, mutants: Tensor, fitnesses: np.ndarray, step: float) -> Tensor:
    """mu + step * sum_i w_i (theta_i - mu), w = centred ranks (ties averaged): ES's update (Salimans et al.
    2017) written on the mutants, a crossover of the whole population rather than of its elites."""
    weights = torch.from_numpy(centered_ranks(fitnesses, ties="average")).to(mu.dtype)
    return mu + step * (weights[:, None] * (mutants - mu[None])).sum(0)
