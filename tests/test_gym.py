"""State-space experiments: sparse wrappers and EPG on Gymnasium MuJoCo envs."""

import json
import math

import gymnasium as gym
import numpy as np
import pytest

from epg_lerobot.envs.gym_envs import SparseForwardReward, make_state_env, register_sparse_envs

# fmt: off
TINY = [  # a state-space epg-adapt run at the smallest size
    "--epg.population", "2", "--epg.elites", "1", "--epg.episodes_per_individual", "1", "--eval_episodes", "1",
    "--test_episodes", "1", "--workers", "0",
]
# fmt: on


class LastReward(gym.Wrapper):
    def step(self, action):
        out = self.env.step(action)
        self.last = float(out[1])
        return out


def test_sparse_reward_is_zero_before_the_threshold_and_the_envs_after():
    inner = LastReward(gym.make("Swimmer-v5"))
    env = SparseForwardReward(inner, threshold=5.0)  # random swimming reaches < 1 m in a whole episode
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(20):
        _, reward, _, _, info = env.step(env.action_space.sample())
        assert reward == 0.0 and not info["is_success"] and info["forward_progress"] < 5.0
    base = env.unwrapped
    qpos, qvel = base.data.qpos.copy(), base.data.qvel.copy()
    qpos[0] += 6.0  # carry the swimmer past the threshold
    base.set_state(qpos, qvel)
    for _ in range(5):
        _, reward, _, _, info = env.step(env.action_space.sample())
        assert info["is_success"] and reward == inner.last and reward != 0.0


def test_sparse_envs_are_registered_and_start_in_random_orientations():
    register_sparse_envs()
    headings = []
    for seed in range(4):
        env = gym.make("epg_lerobot/SparseSwimmer-v5")
        env.reset(seed=seed)
        headings.append(float(env.unwrapped.data.qpos[2]))
    assert len(set(np.round(headings, 6))) == 4 and max(abs(h) for h in headings) <= math.pi
    cheetah = make_state_env("epg_lerobot/SparseHalfCheetah-v5")
    obs, _ = cheetah.reset(seed=0)
    assert obs["agent_pos"].shape == (17,) and gym.spec("epg_lerobot/SparseHalfCheetah-v5").max_episode_steps == 1000


def test_unknown_env_is_refused_with_the_known_ones():
    with pytest.raises(ValueError, match="Swimmer-v5"):
        make_state_env("Walker3D-v9")


@pytest.mark.slow
def test_short_epg_run_on_swimmer_saves_a_policy_that_epg_eval_loads(tmp_path):
    from epg_lerobot.scripts.adapt import main as adapt
    from epg_lerobot.scripts.eval import main as evaluate

    out = tmp_path / "swimmer"
    distill = ["--epg.crossover.distill_steps", "5", "--epg.crossover.classifier_steps", "5", "--epg.child", "distill"]
    assert adapt(["--env", "Swimmer-v5", "--generations", "2", "--output_dir", str(out), *TINY, *distill]) == 0
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["generation"] for r in rows] == [-1, 0, 1] and all(r["lambda"] == 0.0 for r in rows[1:])
    from epg_lerobot.runlog import read_run_log

    log = read_run_log(out / "run.mcap")  # Gym runs are logged too: the elites' episodes, replayable in epg-view
    assert log.scenario == {"env": "Swimmer-v5"} and len(log.metrics) == 3 and {ep.info["generation"] for ep in log.episodes} == {0, 1}
    config = json.loads((out / "pretrained_model" / "config.json").read_text())
    assert config["hidden_dim"] == 20 and "observation.image" not in config["input_features"]
    report = tmp_path / "eval.json"
    assert (
        evaluate(["--env", "Swimmer-v5", "--policy.path", str(out), "--episodes", "2", "--workers", "0", "--output_json", str(report)]) == 0
    )
    assert np.isfinite(json.loads(report.read_text())["eval_return"])


def test_a_gym_run_starts_from_the_same_policy_for_the_same_seed(tmp_path):
    from epg_lerobot.scripts.adapt import main as adapt

    first = []
    for name in ("a", "b"):
        out = tmp_path / name
        assert adapt(["--env", "Reacher-v5", "--algo", "ppo", "--generations", "1", "--output_dir", str(out), *TINY]) == 0
        first.append(json.loads((out / "metrics.jsonl").read_text().splitlines()[0])["eval_return"])
    assert first[0] == first[1]
