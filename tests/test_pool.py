"""EnvPool: the sub-envs rollouts step, in-process or spread over worker processes; only busy ones step."""

import time

import numpy as np
import pytest
import torch

from epg_lerobot.envs.door import DoorEnv
from epg_lerobot.envs.gym_envs import make_state_pool
from epg_lerobot.envs.rollout import EpisodeJob, PolicyActor, collect_episodes
from epg_lerobot.envs.scenario import DoorScenario
from epg_lerobot.envs.vector import make_image_pool
from epg_lerobot.policies.loading import make_state_policy

SCENARIOS = [DoorScenario(horizon=30), DoorScenario(door_offset="0.1,-0.05,0", horizon=30), DoorScenario(horizon=30)]


def reference_frames(scenario: DoorScenario, seed: int, actions: np.ndarray) -> np.ndarray:
    """The frames one plain DoorEnv shows for these actions from this seed."""
    env = DoorEnv(scenario)
    try:
        frames = [env.reset(seed=seed)[0]["pixels"]]
        frames += [env.step(a)[0]["pixels"] for a in actions]
        return np.stack(frames)
    finally:
        env.close()


@pytest.mark.parametrize("workers", [0, 2])
def test_a_pool_steps_only_the_sub_envs_it_is_given(workers):
    """Three door sub-envs (two on one worker): env 1 steps twice, env 0 once, env 2 not at all, and each
    shows exactly the frames of a plain env that took its own actions, so no idle env moved."""
    actions = np.random.default_rng(0).uniform(-1, 1, (2, 4)).astype(np.float32)
    pool = make_image_pool(SCENARIOS, workers)
    try:
        first = pool.reset([0, 1, 2], [3, 4, 5])
        (step1,) = pool.step([1], actions[:1])
        step0, step1b = pool.step([0, 1], np.stack([actions[0], actions[1]]))
        (again,) = pool.step([2], actions[:1])
    finally:
        pool.close()

    def frames(start, *steps):
        return np.stack([start["pixels"], *[s.observation["pixels"] for s in steps]])

    one = reference_frames(SCENARIOS[1], 4, actions)
    np.testing.assert_array_equal(frames(first[1], step1, step1b), one)
    np.testing.assert_array_equal(frames(first[0], step0), reference_frames(SCENARIOS[0], 3, actions[:1]))
    np.testing.assert_array_equal(frames(first[2], again), reference_frames(SCENARIOS[2], 5, actions[:1]))
    assert not np.array_equal(one[0], one[2])  # the actions moved the arm


def test_workers_collect_the_same_episodes_as_in_process():
    """Episodes depend on (seed, actions) only: 2 workers x 2 sub-envs give the in-process episodes bitwise."""
    jobs = [EpisodeJob(seed) for seed in (7, 8, 9, 10, 11)]

    def act(obs, ids):  # a policy of the state, not of which sub-env holds the job
        return np.tanh(np.stack([np.roll(o, 1)[:2] for o in obs["agent_pos"]]) * (1 + np.asarray(ids)[:, None]))

    collected = []
    for workers in (0, 2):
        pool = make_state_pool("Swimmer-v5", workers, count=4)
        try:
            collected.append(collect_episodes(pool, jobs, act))
        finally:
            pool.close()
    for a, b in zip(*collected, strict=True):
        assert a.job == b.job and a.length == b.length == 1000
        np.testing.assert_array_equal(a.actions, b.actions)
        np.testing.assert_array_equal(a.rewards, b.rewards)
        np.testing.assert_array_equal(a.observations["agent_pos"], b.observations["agent_pos"])
        assert a.observations["agent_pos"].dtype == np.float32


def test_a_worker_error_surfaces_with_its_traceback():
    pool = make_state_pool("Swimmer-v5", workers=1)
    try:
        pool.reset([0], [0])
        with pytest.raises(RuntimeError, match="env worker 0 failed"):
            pool.step([0], np.zeros((1, 7), np.float32))  # Swimmer has 2 actuators
    finally:
        pool.close()


def test_a_pool_refuses_more_workers_than_sub_envs():
    with pytest.raises(ValueError, match="number of sub-envs"):
        make_image_pool([DoorScenario()] * 2, workers=3)


def _policy_episodes(workers: int, count: int, jobs, actor, loaded, on_episode=None):
    pool = make_state_pool("Swimmer-v5", workers, count=count)
    try:
        return pool.collect(jobs, loaded, actor, on_episode=on_episode)
    finally:
        pool.close()


@pytest.mark.slow
def test_workers_running_the_policy_collect_the_in_process_episodes_bitwise():
    """Workers that hold a copy of the policy run whole episodes (no message per step): 3 individuals with
    sampled actions, 2 workers x 2 sub-envs, equal the in-process collection on 2 sub-envs bitwise, because
    a batch of jobs shares forward passes the same way wherever it runs."""
    torch.manual_seed(0)
    loaded = make_state_policy(8, 2)
    params = [loaded.policy.get_flat_params() + 0.1 * torch.randn(loaded.policy.num_params) for _ in range(3)]
    jobs = [EpisodeJob(seed, tag={"individual": i}) for i, seed in enumerate((5, 6, 7, 8, 9))]
    actor = PolicyActor(params, [0, 1, 2, 0, 1], noise_seeds=[11, 12, 13, 14, 15])
    seen = []
    in_process = _policy_episodes(0, 2, jobs, actor, loaded)
    in_workers = _policy_episodes(2, 4, jobs, actor, loaded, on_episode=seen.append)
    assert sorted(ep.job.seed for ep in seen) == [5, 6, 7, 8, 9]  # every episode reported as it arrives
    for a, b in zip(in_process, in_workers, strict=True):
        assert a.job is b.job
        np.testing.assert_array_equal(a.actions, b.actions)
        np.testing.assert_array_equal(a.rewards, b.rewards)
        np.testing.assert_array_equal(a.observations["agent_pos"], b.observations["agent_pos"])
    assert not np.array_equal(in_process[0].actions, in_process[3].actions)  # same individual, other seed and noise


@pytest.mark.slow
def test_a_policy_error_in_a_worker_surfaces_and_close_stops_busy_workers():
    """A worker whose policy fails reports its traceback; a collection abandoned mid-batch (as Ctrl-C
    does) leaves no worker behind: close() stops the busy ones at once instead of waiting for their batch."""
    loaded = make_state_policy(8, 2)
    wrong = PolicyActor([torch.zeros(3)], [0])
    with pytest.raises(RuntimeError, match="env worker 0 failed:(.|\n)*flat parameter vector has 3 entries"):
        _policy_episodes(1, 1, [EpisodeJob(0)], wrong, loaded)

    def interrupt(_episode):
        raise KeyboardInterrupt

    pool = make_state_pool("Swimmer-v5", 2, count=2)
    jobs = [EpisodeJob(seed) for seed in range(4)]
    actor = PolicyActor([loaded.policy.get_flat_params()], [0] * 4)
    with pytest.raises(KeyboardInterrupt):
        pool.collect(jobs, loaded, actor, on_episode=interrupt)
    processes = list(pool._processes)
    start = time.perf_counter()
    pool.close()
    assert time.perf_counter() - start < 5 and not any(p.is_alive() for p in processes)


def test_a_worker_that_dies_is_reported_with_its_exit_code():
    pool = make_state_pool("Swimmer-v5", workers=1)
    try:
        pool._processes[0].kill()
        with pytest.raises(RuntimeError, match=r"env worker 0 exited without answering \(exit code -9\)"):
            pool.reset([0], [0])
    finally:
        pool.close()


def test_workers_render_the_door_when_mujoco_gl_is_unset():
    """Workers fork from a server that imports their modules; the renderer's import must come first there,
    setting MUJOCO_GL=egl before MuJoCo loads (unset, the workers' shaders failed to link in epg-adapt). A
    fresh process: this one's server started with the test environment's MUJOCO_GL."""
    import os
    import subprocess
    import sys

    script = (  # the server started first, as the CLIs start it: before anything here imports MuJoCo
        "from epg_lerobot.envs.worker_server import start_early\n"
        "start_early()\n"
        "from epg_lerobot.envs.scenario import DoorScenario\n"
        "from epg_lerobot.envs.vector import make_image_pool\n"
        "pool = make_image_pool([DoorScenario()], 1)\n"
        "import numpy as np\n"
        "pool.reset([0], [7])\n"
        "print('frame', pool.step([0], np.zeros((1, 4), np.float32))[0].observation['pixels'].std() > 0)\n"
        "pool.close()\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "frame True" in done.stdout
