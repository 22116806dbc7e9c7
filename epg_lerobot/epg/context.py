"""What every adaptation algorithm works with: the policy, its value baseline, the envs, and the seeds.

Randomness of generation g comes only from generators seeded by (run seed, g, purpose, ...), so a run
resumed from generation g's checkpoint repeats exactly what the uninterrupted run did. Each episode draws
its action noise from its own generator, so episodes do not depend on which rank or sub-env ran them.
"""

from dataclasses import dataclass, field

import numpy as np
import torch

from epg_lerobot.policies.loading import LoadedPolicy
from epg_lerobot.distributed import SINGLE, Ranks
from epg_lerobot.rollout import Episode, EpisodeJob

TRAIN_SEED_STRIDE = 100_000  # training episode seeds: seed * 10^8 + generation * 10^5 + index, all < EVAL_SEED_BASE


@dataclass
class GenerationResult:
    child: torch.Tensor
    learn_steps: int
    fitness: np.ndarray
    episodes: list[Episode] = field(default_factory=list)
    info: dict = field(default_factory=dict)


@dataclass
class AdaptContext:
    loaded: LoadedPolicy  # its policy module holds whichever parameters are being evaluated or trained
    value_net: torch.nn.Module
    envs: object
    seed: int
    demo: dict[str, torch.Tensor] | None = None
    ranks: Ranks = SINGLE

    def generator(self, generation: int, purpose: int, *keys: int) -> torch.Generator:
        return torch.Generator().manual_seed(int(np.random.SeedSequence([self.seed, generation, purpose, *keys]).generate_state(1)[0]))

    def train_seed(self, generation: int, index: int) -> int:
        return (self.seed % 100) * 1000 * TRAIN_SEED_STRIDE + generation * TRAIN_SEED_STRIDE + index

    @property
    def policy(self):
        return self.loaded.policy

    def rollout(self, params: list[torch.Tensor], episodes_each: int, generation: int, offset: int, purpose: int) -> list[Episode]:
        """Sample `episodes_each` stochastic episodes per parameter vector, split over the ranks; every rank
        gets them all. Episode tags name the individual."""
        jobs = [
            EpisodeJob(self.train_seed(generation, offset + i * episodes_each + k), None, {"individual": i})
            for i in range(len(params))
            for k in range(episodes_each)
        ]
        noise = [self.generator(generation, purpose, job.seed) for job in jobs]

        def act(obs: dict, job_ids: list[int]) -> np.ndarray:
            individuals = np.array([jobs[j].tag["individual"] for j in job_ids])
            batch = self.loaded.batch(obs)
            actions = np.zeros((len(job_ids), self.envs.single_action_space.shape[0]), np.float32)
            with torch.no_grad():
                for i in np.unique(individuals):
                    rows = np.flatnonzero(individuals == i)
                    self.policy.set_flat_params(params[i])
                    dist = self.policy.distribution({k: v[rows] for k, v in batch.items()})
                    eps = torch.stack([torch.randn(dist.mean.shape[1], generator=noise[job_ids[r]]) for r in rows])
                    actions[rows] = (dist.mean + dist.stddev * eps).numpy()
            return actions

        return self.ranks.collect(self.envs, jobs, act)
