"""Random mutation (paper section 4.1): theta_i = mu + sigma_g * eps_i, eps_i ~ N(0, I).

A raw sigma means nothing on a 285k-parameter conv net: measured on the door, sigma 5e-4 moved the action
mean by 0.006 (every individual the same policy, selection picks luck) and sigma 0.02 by 0.35. So sigma is
set by what it does (adaptive parameter noise, Plappert et al. 2018): the RMS distance between the
perturbed and the unperturbed action means on states the parent just visited is brought to a target in
action units, by a few secant steps in log-log space (the distance grows like a power of sigma).
"""

import math
from collections.abc import Callable

import torch


def annealed_sigma(sigma0: float, decay: float, generation: int) -> float:
    """sigma_g = sigma0 * decay^g: wide exploration first, finer steps as the policy improves."""
    return sigma0 * decay**generation


def mutation_noise(population: int, dim: int, generator: torch.Generator, dtype=torch.float32) -> torch.Tensor:
    """eps, (population, dim): the directions; the scale comes from annealed_sigma or calibrate_sigma.
    Perturbing the flat vector perturbs the mean and log-std heads alike."""
    return torch.randn((population, dim), generator=generator, dtype=dtype)


@torch.no_grad()
def action_distances(policy, mu: torch.Tensor, thetas: torch.Tensor, obs: dict[str, torch.Tensor]) -> torch.Tensor:
    """Per individual: sqrt(mean over states and action dims of (mean_theta(s) - mean_mu(s))^2)."""
    policy.set_flat_params(mu)
    parent = policy.distribution(obs).mean
    distances = torch.empty(len(thetas))
    for i, theta in enumerate(thetas):
        policy.set_flat_params(theta)
        distances[i] = (policy.distribution(obs).mean - parent).pow(2).mean().sqrt()
    policy.set_flat_params(mu)
    return distances


def calibrate_sigma(
    distance_of: Callable[[float], float], target: float, sigma: float, max_evaluations: int = 8, rtol: float = 0.02
) -> tuple[float, float]:
    """The sigma whose mean action distance is `target` (within rtol), and the distance it gives.

    `distance_of(sigma)` is the distance the fixed noise directions give at scale sigma. Secant steps on
    log distance against log sigma: exact in one step where the distance is a power law, and monotone
    saturation (tanh layers) only slows it down. Stops after `max_evaluations` with the closest sigma.
    """
    if target <= 0 or sigma <= 0:
        raise ValueError(f"target distance and starting sigma must be > 0, got {target}, {sigma}")
    points: list[tuple[float, float]] = []
    for _ in range(max_evaluations):
        distance = max(distance_of(sigma), 1e-12)
        points.append((sigma, distance))
        if abs(distance / target - 1) <= rtol:
            break
        slope = 1.0
        if len(points) >= 2:
            (s1, d1), (s2, d2) = points[-2], points[-1]
            if s1 != s2 and d1 != d2:
                slope = min(max(math.log(d2 / d1) / math.log(s2 / s1), 0.2), 5.0)
        sigma *= min(max((target / distance) ** (1 / slope), 0.05), 20.0)
    return min(points, key=lambda p: abs(math.log(p[1] / target)))
