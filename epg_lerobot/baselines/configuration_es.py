"""The knobs of `epg-adapt --algo es` (--es.*), apart from the algorithm so that parsing them imports no torch."""

from dataclasses import dataclass


@dataclass
class ESConfig:
    population: int = 24  # perturbed individuals per generation, in antithetic pairs (so even)
    episodes_per_individual: int = 2  # episodes each individual's fitness averages
    sigma: float = 0.02  # perturbation scale, fixed: the step is lr / sigma, so it must not shrink
    lr: float = 1e-4  # step size on the mean

    def validate(self) -> None:
        if self.population < 2 or self.population % 2:
            raise ValueError(f"--es.population must be even and >= 2 (ES perturbs in antithetic pairs), got {self.population}")
        if self.episodes_per_individual < 1:
            raise ValueError(f"--es.episodes_per_individual must be >= 1, got {self.episodes_per_individual}")
        for name in ("sigma", "lr"):
            if getattr(self, name) <= 0:
                raise ValueError(f"--es.{name} must be > 0, got {getattr(self, name)}")
