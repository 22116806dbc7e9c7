"""Image envs (the door, any Meta-World task), one scenario per sub-env: as an EnvPool (what our rollouts step)
or a Gymnasium vector env.

The vector env is for LeRobot's eval loop (`EnvConfig.create_envs`): its sub-envs reset themselves on the
step after an episode ends (next-step autoreset), drawing the next episode's jitter from their own seeded
generator, so a run is reproducible from its seeds. Worker processes are started with "spawn": a child
forked from a parent that holds a GL context hangs.
"""

from collections.abc import Sequence
from functools import partial

import gymnasium as gym
import numpy as np

from epg_lerobot.envs.door import DoorEnv
from epg_lerobot.envs.image_env import SawyerImageEnv
from epg_lerobot.envs.pool import EnvPool
from epg_lerobot.envs.scenario import DoorScenario
from epg_lerobot.envs.task_env import TaskEnv
from epg_lerobot.envs.task_scenario import Scenario


def make_scenario_env(scenario: Scenario, render: bool = True) -> SawyerImageEnv:
    """The env of a DoorScenario (the door) or a TaskScenario (any other task); a top-level function, which
    worker processes unpickle."""
    return DoorEnv(scenario, render=render) if isinstance(scenario, DoorScenario) else TaskEnv(scenario, render=render)


def object_pos_of(scenario: Scenario, seed: int) -> np.ndarray:
    """Where the episode with `seed` puts the scenario's object (the door, for the door), without running it."""
    env = make_scenario_env(scenario, render=False)
    try:
        return env.reset(seed=seed)[1]["object_pos"]
    finally:
        env.close()


def _env_fns(scenarios: Sequence) -> list[partial]:
    if not scenarios:
        raise ValueError("image envs need at least one scenario")
    for scenario in scenarios:
        scenario.validate()
    return [partial(make_scenario_env, scenario) for scenario in scenarios]


def make_image_pool(scenarios: Sequence, workers: int = 0) -> EnvPool:
    """One sub-env per scenario (the door's or a task's), stepped in this process (`workers=0`) or spread over
    `workers` processes."""
    return EnvPool(_env_fns(scenarios), workers)


def make_vector_env(scenarios: Sequence, workers: int = 0) -> gym.vector.VectorEnv:
    """`workers=0` steps every sub-env in this process; otherwise one worker process per sub-env."""
    env_fns = _env_fns(scenarios)
    if workers == 0:
        return gym.vector.SyncVectorEnv(env_fns)
    if workers != len(scenarios):
        raise ValueError(f"workers ({workers}) must be 0 (in-process) or one per scenario ({len(scenarios)})")
    return gym.vector.AsyncVectorEnv(env_fns, context="spawn")
