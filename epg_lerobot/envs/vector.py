"""Vector envs of door scenarios: one scenario (and seed) per sub-env, in-process or one process each.

Worker processes are started with "spawn": a child forked from a parent that holds a GL context hangs.
Sub-envs reset themselves on the step after an episode ends (Gymnasium's next-step autoreset), drawing
the next episode's jitter from their own seeded generator, so a run is reproducible from its seeds.
"""

from collections.abc import Sequence
from functools import partial

import gymnasium as gym

from epg_lerobot.envs.door import DoorEnv
from epg_lerobot.envs.scenario import DoorScenario


def make_vector_env(scenarios: Sequence[DoorScenario], workers: int = 0) -> gym.vector.VectorEnv:
    """`workers=0` steps every sub-env in this process; otherwise one worker process per sub-env."""
    if not scenarios:
        raise ValueError("make_vector_env needs at least one scenario")
    for scenario in scenarios:
        scenario.validate()
    env_fns = [partial(DoorEnv, scenario) for scenario in scenarios]
    if workers == 0:
        return gym.vector.SyncVectorEnv(env_fns)
    if workers != len(scenarios):
        raise ValueError(f"workers ({workers}) must be 0 (in-process) or one per scenario ({len(scenarios)})")
    return gym.vector.AsyncVectorEnv(env_fns, context="spawn")
