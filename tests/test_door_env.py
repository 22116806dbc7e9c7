import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from epg_lerobot.envs.door import DoorEnv, matrix_quat
from epg_lerobot.envs.image_env import SawyerImageEnv
from epg_lerobot.envs.render import CameraRenderer
from epg_lerobot.envs.scenario import DoorScenario
from epg_lerobot.envs.vector import make_vector_env


def green_ball_centroid(env: DoorEnv, camera: CameraRenderer, height: float, flip_back: bool = False) -> np.ndarray:
    """Row/col of the green goal site when it floats at `height` metres."""
    env.model.site_pos[env.model.site("goal").id, 2] = height
    mujoco.mj_forward(env.model, env.data)
    frame = camera.render(env.data).astype(int)
    if flip_back:
        frame = frame[::-1, ::-1]  # what Meta-World's raw corner4 frame looks like
    green = (frame[..., 1] > 120) & (frame[..., 0] < 90) & (frame[..., 2] < 90)
    assert green.sum() >= 4, "the goal ball is not in view"
    return np.argwhere(green).mean(axis=0)


@pytest.mark.parametrize("camera", ["corner4", "corner", "topview"])
def test_images_are_upright(camera):
    env = DoorEnv(DoorScenario(camera=camera, jitter=0.0))
    env.reset(seed=0)
    env.model.site_size[env.model.site("goal").id] = 0.04  # enlarged, then drawn by a renderer of that model
    big_ball = CameraRenderer(env.model, camera, 48)
    low, high = green_ball_centroid(env, big_ball, 0.15), green_ball_centroid(env, big_ball, 0.30)
    if camera == "topview":  # looking straight down: height only scales the ball, it must stay put
        np.testing.assert_allclose(low, high, atol=2.0)
    else:
        assert high[0] < low[0] - 2, f"{camera}: a higher ball must appear higher in the image"
        raw_low, raw_high = green_ball_centroid(env, big_ball, 0.15, True), green_ball_centroid(env, big_ball, 0.30, True)
        assert not raw_high[0] < raw_low[0] - 2, "the check must fail on the raw (rolled) frame"


def test_observation_format():
    env = DoorEnv(DoorScenario())
    obs, info = env.reset(seed=0)
    assert obs["pixels"].shape == (48, 48, 3) and obs["pixels"].dtype == np.uint8
    assert obs["agent_pos"].shape == (4,) and obs["agent_pos"].dtype == np.float32
    assert env.observation_space.contains(obs)
    assert info["is_success"] is False


def test_same_seed_same_episode():
    env = DoorEnv(DoorScenario())
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=7)
        for _ in range(5):
            obs, *_ = env.step(np.array([0.3, -0.2, 0.1, 1.0]))
        runs.append(obs)
    np.testing.assert_array_equal(runs[0]["pixels"], runs[1]["pixels"])
    np.testing.assert_array_equal(runs[0]["agent_pos"], runs[1]["agent_pos"])


@pytest.mark.slow
def test_scripted_expert_opens_the_nominal_door_and_sparse_reward_matches_success():
    env = DoorEnv(DoorScenario())
    low, high = env.scenario.return_bounds  # what EPG's racing relies on
    successes, reward_checks = 0, 0
    for seed in range(50):
        env.reset(seed=seed)
        episode_return = 0.0
        for _ in range(env.scenario.horizon):
            _, reward, terminated, truncated, info = env.step(env.expert_action())
            assert reward in (0.0, 1.0) and reward == float(info["is_success"])
            episode_return += reward
            reward_checks += 1
            if terminated or truncated:
                break
        assert terminated == info["is_success"]
        assert episode_return == (high if info["is_success"] else low)
        successes += info["is_success"]
    assert successes >= 49, f"scripted expert opened the door in {successes}/50 episodes"
    assert reward_checks > 50 * 50


def test_dense_reward_is_shaped():
    env = DoorEnv(DoorScenario(reward="dense"))
    assert env.scenario.return_bounds is None
    env.reset(seed=0)
    rewards = [env.step(env.expert_action())[1] for _ in range(40)]
    assert len(set(np.round(rewards, 6))) > 10 and max(rewards) > 1.0


def test_progress_reward_pays_one_on_success_and_ranks_failures_by_how_close_they_got():
    env = DoorEnv(DoorScenario(reward="progress"))
    assert env.scenario.return_bounds == (0.0, 1.0)  # racing stays on

    def episode_return(expert_steps: int) -> tuple[float, bool]:
        env.reset(seed=3)
        total = 0.0
        for t in range(env.scenario.horizon):
            _, reward, terminated, truncated, info = env.step(env.expert_action() if t < expert_steps else np.zeros(4))
            assert reward >= 0.0
            total += reward
            if terminated or truncated:
                return total, info["is_success"]

    returns = [episode_return(k) for k in (0, 10, 30, 150)]
    assert returns[0] == (0.0, False)  # a hand that never moves gets nothing
    assert 0.0 < returns[1][0] < returns[2][0] < 0.5 and not returns[2][1]  # closer, more; a failure below half
    assert returns[3] == (pytest.approx(1.0), True)


def test_episode_truncates_at_horizon():
    env = DoorEnv(DoorScenario(horizon=7))
    env.reset(seed=0)
    for _ in range(7):
        _, _, terminated, truncated, _ = env.step(np.zeros(4))
    assert truncated and not terminated


def reference_first_frames(scenarios, seeds):
    frames = []
    for scenario, seed in zip(scenarios, seeds, strict=True):
        env = DoorEnv(scenario)
        frames.append(env.reset(seed=seed)[0]["pixels"])
        env.close()
    return np.stack(frames)


@pytest.mark.parametrize("workers", [0, 2])
def test_vector_env_gives_each_sub_env_its_own_correct_images(workers):
    scenarios = [DoorScenario(), DoorScenario(door_offset="0.1,-0.05,0")]
    seeds = [3, 4]
    expected = reference_first_frames(scenarios, seeds)
    assert not np.array_equal(expected[0], expected[1])
    envs = make_vector_env(scenarios, workers=workers)
    try:
        obs, _ = envs.reset(seed=seeds)
        np.testing.assert_array_equal(obs["pixels"], expected)
        obs, rewards, *_ = envs.step(np.zeros((2, 4), np.float32))
        assert obs["pixels"].shape == (2, 48, 48, 3) and rewards.shape == (2,)
    finally:
        envs.close()


def test_vector_env_rejects_mismatched_workers():
    with pytest.raises(ValueError, match="one per scenario"):
        make_vector_env([DoorScenario()] * 3, workers=2)


def test_an_episodes_door_position_is_known_from_its_seed_without_running_it():
    scenario = DoorScenario(door_region="workspace", jitter=0.01)
    env = DoorEnv(scenario, render=False)
    doors = [env.reset(seed=seed)[1]["door_pos"] for seed in (0, 1, 10**7)]
    assert all(np.array_equal(door, scenario.door_pos_of(seed)) for door, seed in zip(doors, (0, 1, 10**7), strict=True))
    assert len({tuple(door) for door in doors}) == 3
    env.close()


def metaworld_step(env: DoorEnv, action) -> tuple[bool, float]:
    """The step through Meta-World's own `step` (what DoorEnv's lean step replaces)."""
    return SawyerImageEnv._physics_step(env, action)


@pytest.mark.parametrize(
    "scenario",
    [
        DoorScenario(reward="dense"),
        DoorScenario(door_offset=(0.1, 0.1, 0.0), reward="dense"),
        DoorScenario(handle_offset=(-0.04, 0.0, 0.0), reward="dense"),
        DoorScenario(door_angle=-0.2, door_offset=(-0.05, 0.03, 0.0), reward="dense"),
    ],
    ids=["nominal", "offset", "handle", "ajar"],
)
def test_lean_door_step_is_bitwise_metaworlds_step(scenario):
    """Same seeds, same actions (the expert's, with noise, so doors open and hands wander), whole episodes:
    every state, observation, success and reward equal to the last bit."""
    lean, reference = DoorEnv(scenario, render=False), DoorEnv(scenario, render=False)
    rng, successes = np.random.default_rng(0), 0
    for seed in range(3):
        lean.reset(seed=seed), reference.reset(seed=seed)
        for _ in range(scenario.horizon):
            noise = rng.normal(0, 0.6 if seed else 0.1, 4)
            action = np.clip(lean.expert_action() + noise, -1, 1).astype(np.float32)
            success, reward = lean._physics_step(action)
            assert (success, reward) == metaworld_step(reference, action)
            np.testing.assert_array_equal(lean._mw_obs, reference._mw_obs)
            for field in ("qpos", "qvel", "mocap_pos", "mocap_quat", "ctrl", "act", "qacc_warmstart"):
                np.testing.assert_array_equal(getattr(lean.data, field), getattr(reference.data, field), err_msg=field)
            successes += success
            if success:
                break
    assert successes > 0, "no episode opened the door: the success test went unchecked"


def test_matrix_quat_is_scipys_and_hands_odd_matrices_to_it():
    for matrix in Rotation.random(200, random_state=0).as_matrix():
        np.testing.assert_array_equal(matrix_quat(matrix), Rotation.from_matrix(matrix).as_quat())
    skewed = np.diag([1.0, 1.0, 1.001])  # not orthogonal: scipy orthogonalises first
    np.testing.assert_array_equal(matrix_quat(skewed), Rotation.from_matrix(skewed).as_quat())
