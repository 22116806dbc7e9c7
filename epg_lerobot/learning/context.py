"""What every adaptation algorithm works with: the policy, its value baseline, the envs, and the seeds.

Randomness of generation g comes only from generators seeded by (run seed, g, purpose, ...), so a run
resumed from generation g's checkpoint repeats exactly what the uninterrupted run did. Each episode draws
its action noise from its own generator, so episodes do not depend on which rank or sub-env ran them.
"""

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
import torch

from epg_lerobot.distributed import SINGLE, Ranks
from epg_lerobot.envs.rollout import Episode, EpisodeJob, PolicyActor
from epg_lerobot.envs.task_scenario import Scenario
from epg_lerobot.learning.focus import Focus, focused_seeds
from epg_lerobot.policies.loading import LoadedPolicy
from epg_lerobot.seeds import generator_seed, training_seed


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
    return_bounds: tuple[float, float] | None = None  # one episode's lowest and highest return, where known
    scenario: Scenario | None = None  # where training episodes run (a curriculum's stage, else the task's); None: each sub-env's own (Gym)
    train_threads: int = 1  # torch threads of the training passes (value fit, PPO, crossover)
    focus: Focus | None = None  # --epg.focus_failed: where this generation's focused doors go (None: off)
    cells_of: Scenario | None = None  # --epg.accept_strata: the training scenario whose region's cells the acceptance doors fill

    def generator(self, generation: int, purpose: int, *keys: int) -> torch.Generator:
        return torch.Generator().manual_seed(generator_seed(self.seed, generation, purpose, *keys))

    def training_seeds(self, generation: int, purpose: int, count: int) -> list[int]:
        """`count` episode seeds from the training range for one purpose of one generation."""
        return [training_seed(self.seed, generation, purpose, k) for k in range(count)]

    def focused_seeds(self, generation: int, purpose: int, count: int) -> list[int]:
        """`training_seeds`, a share of them moved where the parent failed lately (`focus`; without one the same)."""
        return focused_seeds(self.training_seeds(generation, purpose, count), self.seed, generation, purpose, self.focus)

    @contextmanager
    def training(self) -> Iterator[None]:
        """Run a training pass on `train_threads` torch threads, then go back to the one that rollouts use.

        The passes run while the env workers wait for the next rollout, so their cores are free; measured
        on the door (benchmarks/bench_training.py): 2 threads gave the same parameters bitwise, 1.4-1.55x sooner."""
        before = torch.get_num_threads()
        torch.set_num_threads(self.train_threads)
        try:
            yield
        finally:
            torch.set_num_threads(before)

    @property
    def parallel_episodes(self) -> int:
        """How many episodes run at once: every sub-env of every rank (in worker processes, or batched in one)."""
        return self.ranks.world * self.envs.num_envs

    @property
    def policy(self):
        return self.loaded.policy

    def rollout(
        self,
        params: list[torch.Tensor],
        seeds: list[list[int]],
        generation: int,
        purpose: int,
        mean_actions: bool = False,
        individuals: Sequence[int] | None = None,
    ) -> list[Episode]:
        """One episode per seed in seeds[i] for parameter vector i, split over the ranks; every rank gets them
        all, in order. Actions are sampled, or the Gaussian's mean. Each episode's tag "individual" names
        whose it is: individuals[i] (the population index, so a run log names it truly), or i.

        Action noise is drawn from (generation, purpose, episode seed): individuals that share an episode seed
        (common random numbers) share its noise too, so their returns differ by their policies, not by luck.
        """
        names = range(len(params)) if individuals is None else individuals
        jobs = [EpisodeJob(seed, self.scenario, {"individual": names[i]}) for i in range(len(params)) for seed in seeds[i]]
        actor_of = [i for i in range(len(params)) for _ in seeds[i]]
        noise = None if mean_actions else [generator_seed(self.seed, generation, purpose, job.seed) for job in jobs]
        return self.ranks.collect(self.envs, jobs, self.loaded, PolicyActor(params, actor_of, noise))
