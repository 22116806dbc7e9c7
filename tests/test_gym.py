"""State-space experiments: sparse wrappers and EPG on Gymnasium MuJoCo envs."""

import json
import math

import gymnasium as gym
import numpy as np
import pytest
import torch

from epg_lerobot.envs.gym_envs import SparseForwardReward, make_state_env, register_sparse_envs

# fmt: off
TINY = [  # a state-space epg-adapt run at the smallest size
    "--epg.population", "2", "--epg.elites", "1", "--epg.episodes_per_individual", "1", "--eval_episodes", "1",
    "--ppo.episodes", "2", "--es.population", "2", "--es.episodes_per_individual", "1", "--test_episodes", "1",
    "--workers", "0",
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
    from epg_lerobot.cli.adapt import main as adapt
    from epg_lerobot.cli.eval import main as evaluate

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
    from epg_lerobot.cli.adapt import main as adapt

    first = []
    for name in ("a", "b"):
        out = tmp_path / name
        assert adapt(["--env", "Reacher-v5", "--algo", "ppo", "--generations", "1", "--output_dir", str(out), *TINY]) == 0
        first.append(json.loads((out / "metrics.jsonl").read_text().splitlines()[0])["eval_return"])
    assert first[0] == first[1]


def test_a_resumed_run_validates_where_the_uninterrupted_one_does(tmp_path):
    """Stopped after generation 3 and resumed to 7: every row is the straight run's. The checkpoint keeps its
    parent's validation, so a rejected child right after the resume reuses it as in the straight run."""
    from epg_lerobot.cli.adapt import main as adapt

    flags = ["--env", "Reacher-v5", "--epg.keep_parent", "false", *TINY]
    straight, resumed = tmp_path / "straight", tmp_path / "resumed"
    assert adapt([*flags, "--generations", "7", "--output_dir", str(straight)]) == 0
    assert adapt([*flags, "--generations", "4", "--output_dir", str(resumed)]) == 0
    assert adapt([*flags, "--generations", "7", "--output_dir", str(resumed), "--resume", "true"]) == 0
    rows = {out: [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()] for out in (straight, resumed)}
    drop_time = lambda row: {k: v for k, v in row.items() if k != "wall_time"}
    assert [drop_time(r) for r in rows[resumed]] == [drop_time(r) for r in rows[straight]]
    assert rows[straight][5]["eval_reused"]  # generation 4, the resumed run's first: its child was rejected


def test_validating_every_third_generation_changes_nothing_learnt(tmp_path):
    """--eval_every 3: validation runs after generations 2, 5 and the last, the other rows carry the last
    validation marked "evaluated": false, and every learnt figure (fitness, steps, sigma, the policy) is the
    one of validating every generation. (No parent kept, so most children are new; a rejected one, which is
    its parent again, reuses the parent's validation.)"""
    from safetensors.torch import load_file

    from epg_lerobot.cli.adapt import main as adapt

    rows = {}
    for every in (1, 3):
        out = tmp_path / f"every{every}"
        flags = ["--env", "Reacher-v5", "--generations", "7", "--eval_every", str(every), "--epg.keep_parent", "false"]
        assert adapt([*flags, "--output_dir", str(out), *TINY]) == 0
        rows[every] = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    learnt = ("generation", "env_steps", "fitness_mean", "fitness_max", "sigma")
    assert [[r[k] for k in learnt] for r in rows[3][1:]] == [[r[k] for k in learnt] for r in rows[1][1:]]
    assert [r["generation"] for r in rows[3] if r.get("evaluated", True)] == [-1, 2, 5, 6]
    fresh = {every: sum(r.get("evaluated", True) and not r.get("eval_reused") for r in rows[every]) for every in rows}
    assert [rows[every][-1]["eval_env_steps"] for every in rows] == [50 * fresh[every] for every in rows]  # 50-step episodes
    assert fresh[3] < fresh[1]
    assert rows[3][-1]["eval_return"] == rows[1][-1]["eval_return"] != rows[1][1]["eval_return"]
    assert rows[3][0]["eval_return"] == rows[3][1]["eval_return"] == rows[3][2]["eval_return"]  # generations 0, 1 carry the start's
    policies = [load_file(tmp_path / f"every{every}" / "pretrained_model" / "model.safetensors") for every in (1, 3)]
    assert all(torch.equal(policies[0][k], policies[1][k]) for k in policies[0])


@pytest.mark.slow
def test_keep_best_returns_the_best_validated_policy_and_learns_the_same(tmp_path):
    """--keep_best changes what a run returns, not what it learns: the rows are the plain run's, test.json
    names the generation that validated best (ties: the later), and the saved policy is the one a run
    stopped after that generation returns, also when the run was resumed midway."""
    from safetensors.torch import load_file

    from epg_lerobot.cli.adapt import main as adapt

    flags = ["--env", "Reacher-v5", "--epg.keep_parent", "false", "--seed", "3", *TINY]  # seed 3: its best is not its last
    runs = {name: tmp_path / name for name in ("last", "best", "resumed")}
    assert adapt([*flags, "--generations", "6", "--output_dir", str(runs["last"])]) == 0
    assert adapt([*flags, "--generations", "6", "--output_dir", str(runs["best"]), "--keep_best", "true"]) == 0
    assert adapt([*flags, "--generations", "3", "--output_dir", str(runs["resumed"]), "--keep_best", "true"]) == 0
    assert adapt([*flags, "--generations", "6", "--output_dir", str(runs["resumed"]), "--keep_best", "true", "--resume", "true"]) == 0
    rows = {name: [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()] for name, out in runs.items()}
    learnt = lambda name: [[r.get(k) for k in ("generation", "env_steps", "fitness_mean", "eval_return")] for r in rows[name]]
    assert learnt("best") == learnt("last") == learnt("resumed")
    returns = [r["eval_return"] for r in rows["best"]]
    best = max(range(len(returns)), key=lambda k: (returns[k], k)) - 1  # rows start at generation -1
    report = {name: json.loads((runs[name] / "test.json").read_text()) for name in runs}
    assert report["best"]["tested_generation"] == report["resumed"]["tested_generation"] == best
    assert report["last"]["tested_generation"] == 5 and report["last"]["best_validation"] == report["best"]["best_validation"]
    assert 0 <= best < 5, f"the test needs a best generation before the last; validation returns {returns}"
    stopped = tmp_path / "stopped"
    assert adapt([*flags, "--generations", str(best + 1), "--output_dir", str(stopped)]) == 0
    policies = [load_file(out / "pretrained_model" / "model.safetensors") for out in (stopped, runs["best"], runs["resumed"], runs["last"])]
    assert all(torch.equal(policies[0][k], policies[1][k]) and torch.equal(policies[0][k], policies[2][k]) for k in policies[0])
    assert not all(torch.equal(policies[0][k], policies[3][k]) for k in policies[0])
