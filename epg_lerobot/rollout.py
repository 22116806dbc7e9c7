"""Running episodes of many (scenario, seed, policy) jobs on one vector env, with batched policy inference.

Each sub-env takes the next job from a queue as soon as its episode ends, so no env idles while others
finish long episodes. Every episode is reset with its own seed, which makes a collection reproducible
whatever the number of workers. The policy is called once per step for all busy sub-envs.
"""

from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from epg_lerobot.envs.scenario import DoorScenario

# act(observations of the busy sub-envs, the job index of each) -> actions (n, action_dim)
ActFn = Callable[[dict[str, np.ndarray], list[int]], np.ndarray]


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
class _Running:
    job_index: int
    observations: list = field(default_factory=list)
    actions: list = field(default_factory=list)
    rewards: list = field(default_factory=list)


def _take(observation: dict[str, np.ndarray], i: int) -> dict[str, np.ndarray]:
    return {k: v[i] for k, v in observation.items()}


def collect_episodes(
    envs: gym.vector.VectorEnv,
    jobs: Sequence[EpisodeJob],
    act: ActFn,
    keep_observations: bool = True,
    on_episode: Callable[[Episode], None] | None = None,
) -> list[Episode]:
    """Run every job to the end of its episode; episodes come back in job order.

    The vector env runs in Gymnasium's next-step autoreset mode: a sub-env that gets a new job is reset
    explicitly (masked reset, with the job's seed); one left idle auto-resets and its steps are ignored.
    """
    if not jobs:  # e.g. a rank whose share of a small job list is empty
        return []
    n = envs.num_envs
    queue = deque(range(len(jobs)))
    running: list[_Running | None] = [None] * n
    results: list[Episode | None] = [None] * len(jobs)

    def start(env_ids: list[int], observation: dict | None) -> dict:
        seeds: list[int | None] = [None] * n
        scenarios: list[DoorScenario | None] = [None] * n
        for i in env_ids:
            running[i] = _Running(queue.popleft())
            seeds[i] = jobs[running[i].job_index].seed
            scenarios[i] = jobs[running[i].job_index].scenario
        if any(s is not None for s in scenarios):
            envs.set_attr("next_scenario", scenarios)
        if observation is None:
            return envs.reset(seed=seeds)[0]
        mask = np.zeros(n, bool)
        mask[env_ids] = True
        fresh = envs.reset(seed=seeds, options={"reset_mask": mask})[0]
        return {k: np.where(mask.reshape(-1, *[1] * (v.ndim - 1)), fresh[k], v) for k, v in observation.items()}

    obs = start(list(range(min(n, len(queue)))), None)
    while any(r is not None for r in running):
        busy = [i for i in range(n) if running[i] is not None]
        actions = np.zeros((n, *envs.single_action_space.shape), np.float32)
        actions[busy] = act({k: v[busy] for k, v in obs.items()}, [running[i].job_index for i in busy])
        next_obs, rewards, terminated, truncated, infos = envs.step(actions)
        successes = infos.get("is_success", np.zeros(n, bool))
        finished = []
        for i in busy:
            run = running[i]
            if keep_observations:
                run.observations.append(_take(obs, i))
            run.actions.append(actions[i])
            run.rewards.append(float(rewards[i]))
            if terminated[i] or truncated[i]:
                episode = Episode(
                    job=jobs[run.job_index],
                    observations={k: np.stack([o[k] for o in run.observations]) for k in obs} if keep_observations else {},
                    actions=np.stack(run.actions),
                    rewards=np.asarray(run.rewards, np.float32),
                    terminated=bool(terminated[i]),
                    success=bool(successes[i]),
                )
                results[run.job_index] = episode
                if on_episode is not None:
                    on_episode(episode)
                running[i] = None
                finished.append(i)
        obs = next_obs
        if finished and queue:
            obs = start(finished[: len(queue)], obs)
    return results
