"""Gymnasium MuJoCo envs for the paper's state-space experiments (section 5.1), dense and sparse.

Observations are wrapped as {"agent_pos": obs} so that the same rollout collector, policy batching and
crossover classifier (which reads the state) serve these envs and the door alike.

Sparse variants (the paper's): no reward until the robot has moved forward past a threshold from where it
started, the env's own reward after that, and a random initial orientation. Registered as
`epg_lerobot/SparseHalfCheetah-v5` and `epg_lerobot/SparseSwimmer-v5`, so any of our CLIs can name them.
Default thresholds, from a random policy's best forward progress within a 1000-step episode (5 seeds here):
0.40-0.93 m for Swimmer and at most 2.6 m for HalfCheetah (which mostly drifts backwards). 1 m and 5 m lie
just beyond what random actions reach: the reward exists, but only directed locomotion finds it.
"""

import math
from functools import partial

import gymnasium as gym
import numpy as np

from epg_lerobot.envs.pool import EnvPool

SPARSE_THRESHOLDS = {"HalfCheetah-v5": 5.0, "Swimmer-v5": 1.0}
SPARSE_IDS = {f"epg_lerobot/Sparse{base.split('-')[0]}-v5": base for base in SPARSE_THRESHOLDS}
DENSE_IDS = ("Reacher-v5", "Hopper-v5", "HalfCheetah-v5", "Swimmer-v5")


class SparseForwardReward(gym.Wrapper):
    """Zero reward until x has advanced `threshold` metres from the start; then the env's reward."""

    def __init__(self, env: gym.Env, threshold: float, orientation_range: float = math.pi) -> None:
        super().__init__(env)
        if threshold <= 0:
            raise ValueError(f"the sparse threshold must be > 0 m, got {threshold}")
        self.threshold = threshold
        self.orientation_range = orientation_range
        self._x0 = 0.0

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        base = self.env.unwrapped
        qpos, qvel = base.data.qpos.copy(), base.data.qvel.copy()
        qpos[2] = base.np_random.uniform(-self.orientation_range, self.orientation_range)  # heading / pitch
        base.set_state(qpos, qvel)
        self._x0 = float(base.data.qpos[0])
        return base._get_obs(), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        progress = float(self.env.unwrapped.data.qpos[0]) - self._x0
        passed = progress >= self.threshold
        info = {**info, "forward_progress": progress, "is_success": passed}
        return obs, (float(reward) if passed else 0.0), terminated, truncated, info


class StateDict(gym.ObservationWrapper):
    """obs -> {"agent_pos": float32 obs}; actions clipped into the env's box."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(gym.wrappers.ClipAction(env))
        self.observation_space = gym.spaces.Dict({"agent_pos": gym.spaces.Box(-np.inf, np.inf, env.observation_space.shape, np.float32)})

    def observation(self, observation):
        return {"agent_pos": np.asarray(observation, dtype=np.float32)}


def _make_sparse(base_id: str, threshold: float | None = None, **kwargs) -> gym.Env:
    return SparseForwardReward(gym.make(base_id, **kwargs), threshold or SPARSE_THRESHOLDS[base_id])


def register_sparse_envs() -> None:
    for sparse_id, base_id in SPARSE_IDS.items():
        if sparse_id not in gym.registry:
            gym.register(sparse_id, entry_point=partial(_make_sparse, base_id), max_episode_steps=1000)


def make_state_env(env_id: str) -> gym.Env:
    register_sparse_envs()
    if env_id not in gym.registry:
        known = ", ".join([*DENSE_IDS, *SPARSE_IDS])
        raise ValueError(f"unknown Gymnasium env {env_id!r}; the paper's experiments use {known}")
    return StateDict(gym.make(env_id))


def make_state_pool(env_id: str, workers: int = 0, count: int = 1) -> EnvPool:
    """max(count, workers) sub-envs, stepped in this process (`workers=0`) or spread over `workers` processes.
    The pool builds its first env here, so an unknown id fails with make_state_env's message, not in a worker."""
    return EnvPool([partial(make_state_env, env_id)] * max(count, workers), workers)
