"""Every Meta-World v3 task built the way LeRobot builds it (issue #31): `metaworld.MT1(task, seed=42)`, its
first train task set, then the objects drawn from each reset's seed (`seeded_rand_vec`), so a seed is an
episode. Placing objects by hand without `set_task` breaks several tasks' scripted policies; setting the task
as Meta-World does keeps them working. Each task's scripted policy is LeRobot's mapping of `metaworld.policies`.
"""

from dataclasses import dataclass

import metaworld
import mujoco
import numpy as np
from gymnasium.envs.mujoco import MujocoEnv

from epg_lerobot.envs.render import ROLLED_CAMERAS, CameraRenderer
from epg_lerobot.envs.task_names import check_task

MAX_STEPS = 500  # Meta-World's max_path_length for every MT1 task


def make_task_env(task: str):
    """The task's Meta-World env (no rendering of its own), as LeRobot's MetaworldEnv sets it up."""
    mt1 = metaworld.MT1(check_task(task), seed=42)
    env = mt1.train_classes[task]()
    env.set_task(mt1.train_tasks[0])
    env._task_rand_vec = np.array(env._last_rand_vec)  # set_task's scene, a valid one for every task
    env._epg_task = task
    env.reset()
    env._freeze_rand_vec = False  # draw the objects anew each reset ...
    env.seeded_rand_vec = True  # ... from the reset's seed
    return env


def scripted_policy(task: str):
    """Meta-World's scripted expert for `task` (it reads the true object poses from the observation)."""
    from lerobot.envs.metaworld import TASK_POLICY_MAPPING  # LeRobot's task -> metaworld.policies class

    return TASK_POLICY_MAPPING[check_task(task)]()


def randomization(env) -> tuple[np.ndarray, np.ndarray]:
    """The task's own range of its reset vector: the object's position (3), then the goal's where it has one (3)."""
    space = env._random_reset_space
    return np.asarray(space.low, np.float64), np.asarray(space.high, np.float64)


def placed(env, object_offset=(0.0, 0.0, 0.0), jitter: float = 0.01, seed: int = 0) -> np.ndarray:
    """The reset vector of a scene placed by offsets from nominal: the object moved by `object_offset` (m), then
    uniform jitter of +-`jitter` on its x and y from `seed` (the door's rule)."""
    vector = nominal(env)
    vector[:3] += np.asarray(object_offset, np.float64)
    vector[:2] += np.random.default_rng(seed).uniform(-jitter, jitter, 2)
    return vector


class SceneRejected(ValueError):
    """A placement the task's own reset refuses (Meta-World resamples until e.g. object and goal are far enough
    apart, which with a fixed reset vector would never end)."""


def lean_reset(env) -> tuple[np.ndarray, dict]:
    """Meta-World's `reset` for half the physics. It runs the task's reset_model twice, the first time before
    gymnasium's mj_resetData wipes mjData, so the 50 hand-settling steps of that first call are thrown away; all
    it leaves behind is its edits to the model (objects and goal placed) and the env's attributes, which the
    second call sets again. Here the first call settles no hand; the rest is Meta-World's reset line by line.
    Bitwise Meta-World's reset on every task (tests/test_metaworld_tasks.py)."""
    env._reset_hand = lambda steps=50: None  # shadows the method for the first call only
    try:
        env.reset_model()
    finally:
        del env._reset_hand
    env.curr_path_length = 0
    obs, info = MujocoEnv.reset(env)
    env._prev_obs = obs[:18].copy()
    obs[18:36] = env._prev_obs
    return obs.astype(np.float64), info


def reset_placed(env, vector: np.ndarray | None, seed: int):
    """reset(seed) with the objects where `vector` puts them (Meta-World's own mechanism: set_task's frozen
    reset vector), or drawn from the seed where `vector` is None. Raises SceneRejected where the task's reset
    asks for another vector."""
    env._freeze_rand_vec = vector is not None
    env.seed(seed)  # Meta-World's reset ignores its seed argument (LeRobot seeds the same way)
    if vector is None:
        return lean_reset(env)
    env._last_rand_vec = np.asarray(vector, np.float64)
    frozen, calls = type(env)._get_state_rand_vec, []

    def draws():  # a reset draws its vector twice (reset, reset_model); a rejecting task draws again and again
        calls.append(1)
        if len(calls) > 10:
            raise SceneRejected(f"{env.__class__.__name__} rejects the reset vector {np.round(vector, 3).tolist()}")
        return frozen(env)

    env._get_state_rand_vec = draws
    try:
        return lean_reset(env)
    finally:
        del env._get_state_rand_vec


# Tasks whose scripted expert fails at the centre of their range (measured, experiments/metaworld_tasks: sweep-into
# 29/100 there, 91/100 on Meta-World's own scenes): their nominal is set_task's scene instead.
EXPERT_FAILS_AT_CENTRE = ("sweep-into-v3",)


def nominal(env) -> np.ndarray:
    """The task's nominal scene: the centre of its randomisation range, or where the task rejects the centre
    (object and goal ranges too close) or its expert fails there, the reset vector set_task gave it."""
    if getattr(env, "_nominal", None) is None:  # found once per env: finding it costs a reset
        low, high = randomization(env)
        centre = (low + high) / 2
        usable = env._epg_task not in EXPERT_FAILS_AT_CENTRE and resets(env, centre)
        env._nominal = centre if usable else np.array(env._task_rand_vec, np.float64)
    return env._nominal.copy()


def resets(env, vector: np.ndarray) -> bool:
    """Whether the task's reset takes `vector` (see SceneRejected)."""
    try:
        reset_placed(env, vector, 0)
    except SceneRejected:
        return False
    return True


@dataclass(frozen=True)
class ExpertEpisode:
    seed: int
    success: bool
    steps: int  # to the first success, or MAX_STEPS


def expert_episode(env, policy, seed: int, vector: np.ndarray | None = None) -> ExpertEpisode:
    """One episode of the scripted expert from reset(seed) (objects at `vector` where given); it ends at the
    first success."""
    obs, _ = reset_placed(env, vector, seed)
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
        full = renderer.render()
        full = (full[::-1, ::-1] if camera in ROLLED_CAMERAS else full).copy()  # upright as ours
    finally:
        renderer.close()
    return fast, full


def frame_agreement(fast: np.ndarray, full: np.ndarray, tolerance: int = 60) -> float:
    """The fraction of pixels whose largest channel difference is within `tolerance` (of 255)."""
    return float((np.abs(fast.astype(int) - full.astype(int)).max(axis=-1) <= tolerance).mean())
