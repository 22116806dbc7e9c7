"""Random mutation (paper section 4.1): theta_i = mu + sigma_g * eps_i, eps_i ~ N(0, I)."""

import torch


def annealed_sigma(sigma0: float, decay: float, generation: int) -> float:
    """sigma_g = sigma0 * decay^g: wide exploration first, finer steps as the policy improves."""
    return sigma0 * decay**generation


def mutate(mu: torch.Tensor, sigma: float, population: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """Return (thetas, eps), each (population, dim). Perturbing the flat vector perturbs mean and log-std heads alike."""
    eps = torch.randn((population, mu.numel()), generator=generator, dtype=mu.dtype)
    return mu[None] + sigma * eps, eps
