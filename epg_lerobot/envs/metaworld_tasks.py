"""Every Meta-World v3 task built the way LeRobot builds it (issue #31): `metaworld.MT1(task, seed=42)`, its
first train task set, then the objects drawn from each reset's seed (`seeded_rand_vec`), so a seed is an
episode. Placing objects by hand without `set_task` breaks several tasks' scripted policies; setting the task
as Meta-World does keeps them working. Each task's scripted policy is LeRobot's mapping of `metaworld.policies`.
"""

from dataclasses import dataclass

import metaworld
import mujoco
import numpy as np

from epg_lerobot.envs.render import CameraRenderer
from epg_lerobot.envs.task_names import check_task

MAX_STEPS = 500  # Meta-World's max_path_length for every MT1 task


def make_task_env(task: str):
    """The task's Meta-World env (no rendering of its own), as LeRobot's MetaworldEnv sets it up."""
    mt1 = metaworld.MT1(check_task(task), seed=42)
    env = mt1.train_classes[task]()
    env.set_task(mt1.train_tasks[0])
    env.reset()
    env._freeze_rand_vec = False  # draw the objects anew each reset ...
    env.seeded_rand_vec = True  # ... from the reset's seed
    return env


def scripted_policy(task: str):
    """Meta-World's scripted expert for `task` (it reads the true object poses from the observation)."""
    from lerobot.envs.metaworld import TASK_POLICY_MAPPING  # LeRobot's task -> metaworld.policies class

    return TASK_POLICY_MAPPING[check_task(task)]()


@dataclass(frozen=True)
class ExpertEpisode:
    seed: int
    success: bool
    steps: int  # to the first success, or MAX_STEPS


def expert_episode(env, policy, seed: int) -> ExpertEpisode:
    """One episode of the scripted expert from reset(seed); it ends at the first success."""
    obs, _ = env.reset(seed=seed)
    for step in range(MAX_STEPS):
        obs, _, _, truncated, info = env.step(np.clip(policy.get_action(obs), -1.0, 1.0))
        if info["success"]:
            return ExpertEpisode(seed, True, step + 1)
        if truncated:
            break
    return ExpertEpisode(seed, False, MAX_STEPS)


def policy_frame_and_mujocos(env, camera: str = "corner4", size: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """The policy camera's frame by the one-draw-call renderer and MuJoCo's own renderer (full meshes, shadows
    and reflections off) of the same state, both upright."""
    ours = CameraRenderer(env.model, camera, size)
    try:
        fast = ours.render(env.data)
    finally:
        ours.close()
    renderer = mujoco.Renderer(env.model, size, size)
    try:
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        renderer.update_scene(env.data, camera=camera)
        full = renderer.render()[::-1, ::-1].copy()
    finally:
        renderer.close()
    return fast, full


def frame_agreement(fast: np.ndarray, full: np.ndarray, tolerance: int = 60) -> float:
    """The fraction of pixels whose largest channel difference is within `tolerance` (of 255)."""
    return float((np.abs(fast.astype(int) - full.astype(int)).max(axis=-1) <= tolerance).mean())
