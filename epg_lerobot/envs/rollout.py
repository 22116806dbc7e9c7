"""Running episodes of many (scenario, seed, policy) jobs on one env pool, with batched policy inference.

Each sub-env takes the next job from a queue as soon as its episode ends, so no env idles while others
finish long episodes, and a sub-env with no job left is not stepped. Every episode is reset with its own
seed, which makes a collection reproducible whatever the number of workers. The policy is called once per
step for all busy sub-envs.

How a policy acts is data (`PolicyActor`: parameter vectors, who acts in which job, each job's noise seed),
so a worker process holding a copy of the policy can run whole episodes itself (`EnvPool.collect`).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import torch

from epg_lerobot.envs.scenario import DoorScenario

# act(observations of the busy sub-envs, the job index of each) -> actions (n, action_dim)
ActFn = Callable[[dict[str, np.ndarray], list[int]], np.ndarray]


class SubEnvs(Protocol):
    """What collecting needs of an env container (`envs.pool.EnvPool`): sub-envs reset and stepped one by one."""

    num_envs: int

    def reset(self, env_ids: Sequence[int], seeds: Sequence[int], scenarios: Sequence) -> list[dict[str, np.ndarray]]: ...

    def step(self, env_ids: Sequence[int], actions: np.ndarray) -> list: ...

    def stack(self, observations: Sequence[dict[str, np.ndarray]]) -> dict[str, np.ndarray]: ...


class BatchingPolicy(Protocol):
    """What acting needs of a loaded policy (`policies.loading.LoadedPolicy`): the module and its batch builder."""

    policy: torch.nn.Module

    def batch(self, observations: dict[str, np.ndarray]) -> dict[str, torch.Tensor]: ...


@dataclass(frozen=True)
class EpisodeJob:
    seed: int
    scenario: DoorScenario | None = None  # None: the sub-env keeps its scenario
    tag: dict = field(default_factory=dict, hash=False, compare=False)


@dataclass
class Episode:
    job: EpisodeJob
    observations: dict[str, np.ndarray]  # each (T, ...), the observation each action was taken on
    actions: np.ndarray  # (T, action_dim)
    rewards: np.ndarray  # (T,)
    terminated: bool  # ended by the env (door: success; Hopper: a fall), not by the horizon
    success: bool  # info["is_success"] at the last step (False where an env has no notion of success)

    @property
    def length(self) -> int:
        return len(self.rewards)

    @property
    def ret(self) -> float:
        return float(self.rewards.sum())


@dataclass
class PolicyActor:
    """How a policy acts in each job of a collection: individual_of[j]'s parameters, with the Gaussian's
    mean or with noise drawn from its own generator seeded noise_seeds[j] (so an episode's actions do not
    depend on which process or sub-env ran it). Picklable: worker processes get one per batch of episodes."""

    params: list[torch.Tensor]  # flat parameter vectors, one per individual
    individual_of: list[int]  # per job
    noise_seeds: list[int] | None = None  # per job; None: act with the mean

    def subset(self, job_ids: Sequence[int]) -> PolicyActor:
        """The actor of jobs `job_ids` (renumbered 0..), holding only the parameters they use."""
        used = sorted({self.individual_of[j] for j in job_ids})
        renumber = {i: n for n, i in enumerate(used)}
        noise = None if self.noise_seeds is None else [self.noise_seeds[j] for j in job_ids]
        return PolicyActor([self.params[i] for i in used], [renumber[self.individual_of[j]] for j in job_ids], noise)

    def bind(self, loaded: BatchingPolicy) -> ActFn:
        """The act function of `loaded`'s policy (whose module parameters it overwrites)."""
        policy = loaded.policy
        noise = None if self.noise_seeds is None else [torch.Generator().manual_seed(s) for s in self.noise_seeds]
        holds = [-1]  # which individual's parameters the module holds: skip the copy when unchanged

        def act(obs: dict, job_ids: list[int]) -> np.ndarray:
            individuals = [self.individual_of[j] for j in job_ids]
            batch = loaded.batch(obs)
            with torch.no_grad():
                if len(set(individuals)) > 1:  # several policies this step: one batched forward for them all
                    dist = policy.population_distribution(torch.stack([self.params[i] for i in individuals]), batch)
                else:
                    if holds[0] != individuals[0]:
                        policy.set_flat_params(self.params[individuals[0]])
                        holds[0] = individuals[0]
                    dist = policy.distribution(batch)
                if noise is None:
                    return dist.mean.numpy()
                eps = torch.stack([torch.randn(dist.mean.shape[1], generator=noise[j]) for j in job_ids])
                return (dist.mean + dist.stddev * eps).numpy()

        return act


@dataclass
class _Running:
    job_index: int
    observation: dict[str, np.ndarray]  # the one the next action is taken on
    observations: list = field(default_factory=list)
    actions: list = field(default_factory=list)
    rewards: list = field(default_factory=list)


def collect_episodes(
    envs: SubEnvs,
    jobs: Sequence[EpisodeJob],
    act: ActFn,
    keep_observations: bool = True,
    on_episode: Callable[[Episode], None] | None = None,
) -> list[Episode]:
    """Run every job to the end of its episode; episodes come back in job order.

    A sub-env that gets a new job is reset with the job's seed (and scenario); only busy sub-envs step.
    """
    queue = deque(range(len(jobs)))
    running: list[_Running | None] = [None] * envs.num_envs
    results: list[Episode | None] = [None] * len(jobs)

    def start(env_ids: list[int]) -> None:
        taken = [queue.popleft() for _ in env_ids]
        observations = envs.reset(env_ids, [jobs[j].seed for j in taken], [jobs[j].scenario for j in taken])
        for i, j, observation in zip(env_ids, taken, observations, strict=True):
            running[i] = _Running(j, observation)

    start(list(range(min(envs.num_envs, len(queue)))))
    while any(r is not None for r in running):
        busy = [i for i, r in enumerate(running) if r is not None]
        actions = np.asarray(act(envs.stack([running[i].observation for i in busy]), [running[i].job_index for i in busy]), np.float32)
        finished = []
        for i, action, step in zip(busy, actions, envs.step(busy, actions), strict=True):
            run = running[i]
            if keep_observations:
                run.observations.append(run.observation)
            run.actions.append(action)
            run.rewards.append(step.reward)
            run.observation = step.observation
            if step.terminated or step.truncated:
                episode = Episode(
                    job=jobs[run.job_index],
                    observations=envs.stack(run.observations) if keep_observations else {},
                    actions=np.stack(run.actions),
                    rewards=np.asarray(run.rewards, np.float32),
                    terminated=step.terminated,
                    success=step.success,
                )
                results[run.job_index] = episode
                if on_episode is not None:
                    on_episode(episode)
                running[i] = None
                finished.append(i)
        if finished and queue:
            start(finished[: len(queue)])
    return results
