"""Door env throughput, every figure measured side by side in one run.

    .venv/bin/python benchmarks/bench_env.py --steps 3000

Rows: raw MuJoCo (the env step's mj_step calls alone, frame_skip of them, the hand's mocap moved as the action
asks: the machine's limit), and the same as a plain Python loop of single mj_step calls timed whole (issue
#33's yardstick: 26,559 mj_step/s when it was filed); Meta-World's own step and DoorEnv's lean step, both
without rendering; 48x48 pixel steps with Meta-World's default render settings (4x MSAA, shadows, reflections,
full meshes); MuJoCo's renderer with fast settings (no MSAA, shadows or reflections) but full meshes; DoorEnv
(lean step, our one-draw-call renderer: what every rollout uses); and the vector env with one worker process
per core (the whole machine).
Actions are uniform random; episodes reset at the horizon like a rollout would.

Then whole episodes of the shipped BC policy (its forward included) on 20 validation seeds, as the runner
collects them (`EnvPool.collect`): in this process, and on one worker process per core; their ratio is how
the workers scale. Run it unpinned: pinned to one core (taskset) the worker rows share it.
"""

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from epg_lerobot.envs.door import DoorEnv  # noqa: E402
from epg_lerobot.envs.rollout import PolicyActor  # noqa: E402
from epg_lerobot.envs.scenario import DoorScenario  # noqa: E402
from epg_lerobot.envs.vector import make_image_pool, make_vector_env  # noqa: E402
from epg_lerobot.evaluation import eval_jobs  # noqa: E402
from epg_lerobot.seeds import VALIDATION  # noqa: E402

BC_POLICY = "policies/door_bc"


def raw_physics(env: DoorEnv, steps: int) -> float:
    """mj_step x frame_skip per env step, timed alone: mocap and gripper set from a random action, as a step does."""
    mw, rng, horizon = env._mw, np.random.default_rng(0), env.scenario.horizon
    env.reset(seed=0)
    elapsed = 0.0
    for t in range(steps):
        if t % horizon == 0:
            mw.reset()
        action = rng.uniform(-1, 1, 4)
        mw.data.mocap_pos[0] = np.clip(mw.data.mocap_pos[0] + action[:3] * mw.action_scale, mw.mocap_low, mw.mocap_high)
        mw.data.ctrl[:] = (action[3], -action[3])
        start = time.perf_counter()
        mujoco.mj_step(mw.model, mw.data, nstep=mw.frame_skip)
        elapsed += time.perf_counter() - start
    return steps / elapsed


def raw_loop(env: DoorEnv, steps: int) -> float:
    """Env steps/s of a Python loop of single mj_step calls, frame_skip per env step, timed with the loop."""
    mw, rng, horizon = env._mw, np.random.default_rng(0), env.scenario.horizon
    env.reset(seed=0)
    start = time.perf_counter()
    for t in range(steps):
        if t % horizon == 0:
            mujoco.mj_resetData(mw.model, mw.data)
        mw.data.mocap_pos[0] += rng.uniform(-1, 1, 3) * mw.action_scale
        for _ in range(mw.frame_skip):
            mujoco.mj_step(mw.model, mw.data)
    return steps / (time.perf_counter() - start)


def metaworld_steps(env: DoorEnv, steps: int, after_step=None) -> float:
    """Meta-World's own step loop (no DoorEnv wrapper), optionally calling `after_step(mw)` each step."""
    mw, rng, scenario = env._mw, np.random.default_rng(0), env.scenario
    env.reset(seed=0)
    start = time.perf_counter()
    for t in range(steps):
        if t % scenario.horizon == 0:
            mw.reset()
        mw.step(rng.uniform(-1, 1, 4).astype(np.float32))
        if after_step is not None:
            after_step(mw)
    return steps / (time.perf_counter() - start)


def mujoco_render(steps: int, scenario: DoorScenario, fast: bool) -> float:
    """MuJoCo's own renderer on the full meshes at the policy's resolution: Meta-World's visual settings
    untouched, or (`fast`) without MSAA, shadows and reflections."""
    env = DoorEnv(scenario, render=False)
    if fast:
        env.model.vis.quality.offsamples = 0
    renderer = mujoco.Renderer(env.model, scenario.image_size, scenario.image_size)
    if fast:
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0

    def render(mw) -> None:
        renderer.update_scene(mw.data, camera=scenario.camera)
        renderer.render()

    try:
        return metaworld_steps(env, steps, render)
    finally:
        renderer.close()


def door_env(steps: int, scenario: DoorScenario, render: bool = True) -> float:
    env = DoorEnv(scenario, render=render)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 4))
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def vector_env(steps: int, scenario: DoorScenario, workers: int) -> float:
    envs = make_vector_env([scenario] * workers, workers=workers)
    rng = np.random.default_rng(0)
    envs.reset(seed=list(range(workers)))
    envs.step(rng.uniform(-1, 1, (workers, 4)).astype(np.float32))  # workers are warm
    start = time.perf_counter()
    for _ in range(steps // workers):
        envs.step(rng.uniform(-1, 1, (workers, 4)).astype(np.float32))
    elapsed = time.perf_counter() - start
    envs.close()
    return (steps // workers) * workers / elapsed


def policy_episodes(scenario: DoorScenario, workers: int, episodes: int) -> float:
    """Env steps/s of whole BC-policy episodes collected as the runner collects them (one warm-up batch first,
    so the workers hold the policy)."""
    import torch

    from epg_lerobot.policies.loading import load_policy

    torch.set_num_threads(1)  # as the runner's rollouts
    loaded = load_policy(BC_POLICY)
    envs = make_image_pool([scenario] * max(1, workers), workers)
    actor = PolicyActor([loaded.policy.get_flat_params()], [0] * episodes)
    jobs = eval_jobs([scenario], episodes, seed=0, split=VALIDATION)
    try:
        envs.collect(jobs[: max(1, workers)], loaded, actor, keep_observations=False)
        start = time.perf_counter()
        steps = sum(e.length for e in envs.collect(jobs, loaded, actor, keep_observations=False))
        return steps / (time.perf_counter() - start)
    finally:
        envs.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--image-size", type=int, default=48)
    parser.add_argument("--episodes", type=int, default=20, help="BC-policy episodes per collection row")
    args = parser.parse_args()
    scenario = DoorScenario(image_size=args.image_size)
    default_steps = max(200, args.steps // 10)  # the slow baseline needs fewer steps for a stable figure
    cores = os.cpu_count() or 1
    rows = [
        ("raw MuJoCo (mj_step x frame_skip)", raw_physics(DoorEnv(scenario, render=False), args.steps)),
        ("raw MuJoCo, Python loop of single mj_step", raw_loop(DoorEnv(scenario, render=False), args.steps)),
        ("Meta-World step, no rendering", metaworld_steps(DoorEnv(scenario, render=False), args.steps)),
        ("DoorEnv lean step, no rendering", door_env(args.steps, scenario, render=False)),
        (f"pixels {args.image_size}x{args.image_size}, Meta-World default render", mujoco_render(default_steps, scenario, fast=False)),
        ("pixels, MuJoCo renderer, fast settings", mujoco_render(args.steps // 2, scenario, fast=True)),
        ("pixels, DoorEnv one-draw renderer (1 core)", door_env(args.steps, scenario)),
        (f"pixels, vector env, {cores} worker processes (all cores)", vector_env(args.steps, scenario, workers=cores)),
    ]
    one, every = policy_episodes(scenario, 0, args.episodes), policy_episodes(scenario, cores, args.episodes)
    rows += [("BC-policy episodes, in process (1 core)", one), (f"BC-policy episodes, {cores} worker processes", every)]
    physics, loop, default = rows[0][1], rows[1][1], rows[4][1]
    print(f"{'configuration':<52} {'steps/s':>9} {'/ raw':>10} {'/ raw loop':>10} {'x default':>10}")
    for name, rate in rows:
        print(f"{name:<52} {rate:>9.0f} {rate / physics:>10.3f} {rate / loop:>10.3f} {rate / default:>10.1f}")
    print(f"{cores} workers collect {every / one:.2f}x the episode steps of one process")
    print(f"({os.cpu_count()} CPUs, MUJOCO_GL={os.environ['MUJOCO_GL']}, {args.steps} steps per row)")


if __name__ == "__main__":
    main()
