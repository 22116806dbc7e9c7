"""`--task`: every Meta-World v3 task behind the door's CLIs (issue #31). The door stays the default and a
DoorScenario; any other task is a TaskScenario in a TaskEnv, placed by offsets from its nominal scene inside
its measured workspace."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from epg_lerobot.cli import parse_config
from epg_lerobot.cli.eval import EvalConfig
from epg_lerobot.cli.record import RecordConfig
from epg_lerobot.configs.adapt import AdaptConfig
from epg_lerobot.envs.scenario import DOOR_TASK, DoorScenario, ScenarioError
from epg_lerobot.envs.task_names import TASKS
from epg_lerobot.envs.task_scenario import WORKSPACES_FILE, SceneFlags, TaskScenario, scenario_from_dict, task_defaults

BIN = Path(sys.executable).parent
ROOT = Path(__file__).resolve().parents[1]


def test_the_door_stays_the_default_of_every_cli():
    """No --task: the same DoorScenario as before --task existed (the main job's 5 cm included)."""
    assert parse_config(AdaptConfig, []).scenario.plain() == DoorScenario(door_offset=0.05)
    assert parse_config(RecordConfig, []).scenario.plain() == DoorScenario(jitter=0.0)
    assert parse_config(EvalConfig, []).scenario.plain() == DoorScenario()
    assert parse_config(AdaptConfig, ["--task", DOOR_TASK, "--object-offset", "0.03"]).scenario.plain() == DoorScenario(door_offset=0.03)


def test_a_task_takes_the_clis_offset_under_either_name_and_its_measured_defaults():
    drawer = parse_config(AdaptConfig, ["--task", "drawer-open-v3"]).scenario.plain()
    defaults = task_defaults("drawer-open-v3")
    expected = TaskScenario("drawer-open-v3", (0.05, 0.05, 0.0), horizon=defaults.horizon, camera=defaults.camera, reward=defaults.reward)
    assert drawer == expected
    moved = parse_config(AdaptConfig, ["--task", "drawer-open-v3", "--object-offset", "0.02,0,0"]).scenario.plain()
    assert moved.object_offset == (0.02, 0.0, 0.0) and moved.task == "drawer-open-v3"
    assert parse_config(EvalConfig, ["--task", "drawer-open-v3", "--door-offset", "0.02,0,0"]).scenario.plain().object_offset == (
        0.02,
        0.0,
        0.0,
    )
    region = parse_config(EvalConfig, ["--task", "drawer-open-v3", "--object-region", "workspace"]).scenario.plain()
    assert region.region == defaults.workspace


@pytest.mark.parametrize(
    ("config", "flags", "reward"),
    [
        (AdaptConfig, [], "sparse"),  # the door's main job
        (AdaptConfig, ["--task", DOOR_TASK], "sparse"),
        (AdaptConfig, ["--task", "push-v3"], "progress"),
        (AdaptConfig, ["--task", "push-v3", "--reward", "sparse"], "sparse"),
        (RecordConfig, ["--task", "push-v3"], "sparse"),  # a dataset's next.reward is LeRobot's 0/1 success
        (EvalConfig, ["--task", "push-v3"], "sparse"),
    ],
)
def test_epg_adapt_rewards_a_task_by_its_progress_and_the_door_by_success_unless_told(config, flags, reward):
    assert parse_config(config, flags).scenario.plain().reward == reward


@pytest.mark.parametrize(
    ("flags", "error"),
    [
        (["--task", "drawr-open-v3"], "unknown Meta-World task 'drawr-open-v3'; the closest: drawer-open-v3"),
        (
            ["--task", "drawer-open-v3", "--object-offset", "0.3,0,0"],
            r"object_offset x = 0.3 m is outside drawer-open-v3.s measured workspace .* \[-0.15, 0.15\] m",
        ),
        (["--task", "drawer-open-v3", "--object-region", "0:0.4,0,0"], "object_region '0:0.4,0,0': corner x = 0.4 m is outside"),
        (["--task", "drawer-open-v3", "--handle-offset", "0.01,0,0"], "are the door's: drawer-open-v3 has neither"),
        (["--task", "drawer-open-v3", "--goal-offset", "0.01"], "drawer-open-v3 has no goal to move"),
        (["--task", "reach-v3", "--goal-offset", "0.5,0,0"], r"goal_offset x = 0.5 m is outside reach-v3's goal range"),
        (["--goal-offset", "0.01"], "the door has no goal to move"),
    ],
)
def test_bad_tasks_and_offsets_outside_the_workspace_are_refused(flags, error):
    with pytest.raises(ScenarioError, match=error):
        parse_config(EvalConfig, flags).scenario.validate()


def test_the_cli_refuses_an_unknown_task_at_once_with_the_closest_names(tmp_path):
    done = subprocess.run(
        [BIN / "epg-adapt", "--task", "pick-plce-v3", "--output_dir", str(tmp_path / "run")], capture_output=True, text=True
    )
    assert done.returncode == 2 and "the closest: pick-place-v3" in done.stderr and not (tmp_path / "run").exists()


def test_every_task_has_a_measured_workspace_horizon_and_camera():
    """The sweep's data file covers the 49 tasks beside the door; each workspace holds the nominal scene."""
    measured = json.loads(WORKSPACES_FILE.read_text())
    assert sorted(measured) == sorted(t for t in TASKS if t != DOOR_TASK)
    for task in measured:
        defaults = task_defaults(task)
        assert defaults.workspace.contains((0.0, 0.0, 0.0)) and 100 <= defaults.horizon <= 500, task
        TaskScenario(task, horizon=defaults.horizon).validate()


def test_the_table_reads_the_last_validation_at_the_shift_of_stages_that_stop_short_from_test_json(tmp_path, monkeypatch):
    """Stages that end short of the shift validate there once more, after the loop (test.json, not metrics.jsonl):
    the row's last validation there is that one, whether it won `--keep_best` (then it is the best too) or lost."""
    monkeypatch.syspath_prepend(str(ROOT / "experiments"))
    from task_table import epg_fields

    stage = [(-1, 1.0, 0.0), (0, 0.5, 0.8), (1, 1.0, 0.6), (2, 0.5, 0.9)]  # (generation, stage, validation): out and back
    rows = [
        {"generation": g, "region_fraction": f, "success_rate": v, "env_steps": 100 * (g + 1), "wall_time": g + 2.0} for g, f, v in stage
    ]
    (tmp_path / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (tmp_path / "adapt_config.json").write_text(json.dumps({"curriculum": {"target_budget": 0}, "keep_best": True}))
    test = {"successes": 30, "episodes": 100, "success_rate": 0.3, "ci95": [0.2, 0.4], "scenario": {"reward": "progress"}}
    test |= {"tested_generation": 1, "learning_env_steps": 300}
    for after, best in ((0.7, {"generation": 2, "success_rate": 0.7, "validated_after_the_stages": True}), (0.3, None)):
        report = {**test, "validation_after_the_stages": {"generation": 2, "success_rate": after}}
        (tmp_path / "test.json").write_text(json.dumps({**report, "best_validation": best or {"generation": 1, "success_rate": 0.6}}))
        row = epg_fields(tmp_path)
        assert (row["epg_validation_best"], row["epg_validation_last"]) == ((0.7, 0.7) if best else (0.6, 0.3))


def test_each_tasks_reward_is_the_choice_measured_by_validation(monkeypatch):
    """The package file carries experiments/task_table.py's choice per task; the rule: progress, unless success alone
    validated higher on average over the same 3 or more seeds."""
    monkeypatch.syspath_prepend(str(ROOT / "experiments"))
    from task_table import REWARD_CHOICES as CHOICES
    from task_table import choose_reward as choose

    choices = json.loads(CHOICES.read_text())
    assert {t: task_defaults(t).reward for t in choices} == {t: c["chosen"] for t, c in choices.items()}
    seeds3 = {"progress": {0: 0.6, 1: 0.9, 2: 0.9}, "sparse": {0: 1.0, 1: 0.9, 2: 0.95}}
    assert choose(seeds3)["chosen"] == "sparse"
    assert choose({"progress": {0: 0.6}, "sparse": {0: 1.0}})["chosen"] == "progress"  # one seed decides nothing
    assert choose({**seeds3, "progress": {0: 0.95, 1: 1.0, 2: 0.9}})["chosen"] == "progress"  # a tie keeps progress
    assert choose({})["chosen"] == "progress"


def test_a_scenario_saved_by_a_sidecar_or_log_comes_back_as_itself():
    for scenario in (DoorScenario(door_offset=0.05), TaskScenario("reach-v3", (0.02, 0.0, 0.0), goal_offset=(0.0, 0.03, 0.0))):
        assert scenario_from_dict(json.loads(json.dumps(scenario.to_dict()))) == scenario


def test_a_task_env_places_its_object_by_the_offset_and_repeats_a_seed():
    """The object the observation reports moves with the offset (x only for the drawer: in y its handle does
    not follow rigidly), the same seed is the same scene and frame, and the hand's start is jittered."""
    from epg_lerobot.envs.vector import make_scenario_env

    env = make_scenario_env(TaskScenario("drawer-open-v3", jitter=0.01))
    try:
        obs, info = env.reset(seed=7)
        again, info_again = env.reset(seed=7)
        env.next_scenario = env.scenario.at((0.05, 0.0, 0.0))
        shifted, info_shifted = env.reset(seed=7)
        other, _ = env.reset(seed=8)
    finally:
        env.close()
    np.testing.assert_array_equal(obs["pixels"], again["pixels"])
    np.testing.assert_array_equal(info["object_pos"], info_again["object_pos"])
    np.testing.assert_allclose(info_shifted["object_pos"] - info["object_pos"], (0.05, 0.0, 0.0), atol=1e-9)
    assert not np.array_equal(obs["agent_pos"], other["agent_pos"]) and obs["pixels"].std() > 10


@pytest.mark.parametrize("task", ["push-v3", "push-back-v3", "pick-place-v3"])
def test_a_task_episode_does_not_depend_on_the_episodes_its_env_ran_before(task):
    """A worker's env runs whichever episodes it is given, so an episode must be its seed's alone: a fresh env and
    one that first ran an expert episode with the object moved give the same observations (frame and state),
    rewards, flags and infos (push and push-back drew their goal where the episode before left it, one pixel of
    the reset frame, until TaskEnv placed its target sites; all 49 tasks checked so once, these three kept)."""
    from epg_lerobot.envs.vector import make_scenario_env

    nominal = TaskScenario(task, horizon=100)

    def trace(env, actions) -> list:
        env.next_scenario = nominal
        seen = [env.reset(seed=77)]
        seen += [env.step(action) for action in actions]
        return seen

    fresh, used = (make_scenario_env(nominal) for _ in range(2))
    try:
        used.next_scenario = TaskScenario(task, object_offset=(0.03, 0.03, 0.0), horizon=100)
        used.reset(seed=11)
        for _ in range(100):
            if used.step(used.expert_action())[2]:
                break
        actions = [np.full(4, 0.5, np.float32), *(np.linspace(-1, 1, 4, dtype=np.float32) * s for s in (1, -1, 0.5))]
        for step_fresh, step_used in zip(trace(fresh, actions), trace(used, actions), strict=True):
            for a, b in zip(step_fresh, step_used, strict=True):
                if isinstance(a, dict):
                    assert a.keys() == b.keys()
                    for key in a:
                        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
                else:
                    assert a == b
    finally:
        fresh.close()
        used.close()


def test_a_task_env_refuses_another_task_or_camera_after_it_is_built():
    from epg_lerobot.envs.vector import make_scenario_env

    env = make_scenario_env(TaskScenario("reach-v3", horizon=100))
    try:
        with pytest.raises(ValueError, match="task, camera and image size are fixed"):
            env.next_scenario = TaskScenario("push-v3", horizon=100)
    finally:
        env.close()


@pytest.mark.slow
@pytest.mark.parametrize("task", [t for t in TASKS if t != DOOR_TASK])
def test_every_task_env_renders_and_its_expert_solves_it_at_nominal(task):
    """Through the env a user gets (rendering, jitter, the measured horizon): the expert solves >= 2 of 3 test
    seeds at the nominal scene, and the frame is a picture."""
    from epg_lerobot.envs.vector import make_scenario_env

    env = make_scenario_env(SceneFlags(task=task).plain().validate())
    successes = 0
    try:
        for seed in (10**7, 10**7 + 1, 10**7 + 2):
            obs, _ = env.reset(seed=seed)
            assert obs["pixels"].shape == (48, 48, 3) and obs["pixels"].std() > 10
            for _ in range(env.scenario.horizon):
                _, _, success, truncated, _ = env.step(env.expert_action())
                if success or truncated:
                    break
            successes += success
    finally:
        env.close()
    assert successes >= 2


def test_a_successful_episode_returns_exactly_one_under_the_progress_reward():
    """Rewards are summed in float32 (Episode.ret), where rises of any size would leave two successes 1 +- 1e-8
    apart and the acceptance test would take a tied child as better; paid in whole steps, each returns 1."""
    from epg_lerobot.envs.rollout import EpisodeJob
    from epg_lerobot.evaluation import expert_episodes

    scenario = SceneFlags(task="door-unlock-v3", reward="progress").plain().validate()
    episodes = expert_episodes([EpisodeJob(seed, scenario) for seed in range(4)])
    assert all(ep.success for ep in episodes)
    assert [ep.ret for ep in episodes] == [1.0] * 4


@pytest.mark.slow
def test_a_new_users_path_for_a_task_is_one_command_each(tmp_path):
    """README's path for a task other than the door, with only --task (and tiny budgets): the folders follow
    the task, the policy remembers it, the run log says it, and another task's policy is refused by name."""
    from epg_lerobot.runlog import read_run_log

    def cli(*args: str) -> subprocess.CompletedProcess:
        done = subprocess.run([BIN / args[0], *args[1:]], capture_output=True, text=True, cwd=tmp_path)
        assert done.returncode == 0, done.stderr[-2000:]
        return done

    cli("epg-record", "--task", "reach-v3", "--augment", "1")
    cli("epg-train", "--task", "reach-v3", "--steps", "20")
    assert json.loads((tmp_path / "policies" / "reach_bc" / "pretrained_model" / "epg_lerobot.json").read_text())["task"] == "reach-v3"
    cli("epg-eval", "--task", "reach-v3", "--episodes", "2", "--workers", "0", "--output_json", "eval.json")
    assert json.loads((tmp_path / "eval.json").read_text())["results"][0]["object_offset"] == [0.0, 0.0, 0.0]
    tiny = ["--generations", "1", "--epg.population", "4", "--eval_episodes", "2", "--test_episodes", "2", "--workers", "0"]
    cli("epg-adapt", "--task", "reach-v3", "--object-offset", "0.02", *tiny)
    log = read_run_log(tmp_path / "outputs" / "adapt" / "epg_reach0.02_seed0" / "run.mcap")
    assert log.scenario["task"] == "reach-v3" and log.episodes and all(e.info["object_offset"] == [0.02, 0.02, 0.0] for e in log.episodes)
    assert "@ object +0.020,+0.020,+0.000" in log.episodes[0].label  # what epg-view lists
    curriculum = ["--object-region", "0:0.04,0:0.02,0", "--curriculum.start", "0.5", "--output_dir", "curriculum"]
    cli("epg-adapt", "--task", "reach-v3", *curriculum, *tiny)
    rows = [json.loads(line) for line in (tmp_path / "curriculum" / "metrics.jsonl").read_text().splitlines()]
    assert rows[0]["train_region"] == "0.0000:0.0200,0.0000:0.0100,0.0000:0.0000" and rows[0]["region_fraction"] == 0.5
    refused = subprocess.run(
        [BIN / "epg-eval", "--task", "push-v3", "--policy.path", "policies/reach_bc", "--episodes", "1"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert refused.returncode == 2 and "was trained on reach-v3, this run's task is push-v3" in refused.stderr


def test_a_tasks_demo_moves_with_its_object(tmp_path):
    """A task's recorded demo is a demo source as the door's is: its object's position comes back from the
    recording's scenario and seed, and the demo moved with the object solves the task 3 cm away (where it
    applies: experiments/task_moved_demo.py)."""
    from epg_lerobot.cli.record import record
    from epg_lerobot.datasets.moved_demo import demo_teacher, load_demo_path
    from epg_lerobot.datasets.record import record_demo_episode
    from epg_lerobot.envs.vector import make_scenario_env, object_pos_of

    root = tmp_path / "button"
    record(parse_config(RecordConfig, ["--task", "button-press-topdown-v3", "--augment", "0", "--root", str(root), "--repo_id", "t/b"]))
    demo = load_demo_path(root, "t/b")
    np.testing.assert_array_equal(demo.object_pos, object_pos_of(SceneFlags(task="button-press-topdown-v3", jitter=0.0).plain(), 0))
    env = make_scenario_env(SceneFlags(task="button-press-topdown-v3", object_offset=(0.03, 0.03, 0.0)).plain())
    try:
        frames = record_demo_episode(env, 10**7, demo_teacher(demo))
    finally:
        env.close()
    assert frames[-1]["next.success"][0]


def test_epg_eval_takes_a_tasks_offsets_under_either_name():
    both = parse_config(EvalConfig, ["--task", "reach-v3", "--object-offsets", "0;0.02,0,0"]).scenarios()
    assert [s.object_offset for s in both] == [(0.0, 0.0, 0.0), (0.02, 0.0, 0.0)]
    assert [s.object_offset for s in parse_config(EvalConfig, ["--task", "reach-v3", "--door-offsets", "0;0.02,0,0"]).scenarios()] == [
        s.object_offset for s in both
    ]
    with pytest.raises(ValueError, match="name one thing"):
        parse_config(EvalConfig, ["--door-offsets", "0", "--object-offsets", "0.02"]).scenarios()


def test_a_region_replaces_the_clis_default_offset():
    """epg-adapt's default 5 cm leaves push-v3's workspace; with --object-region it is not the scene's offset."""
    scene = parse_config(AdaptConfig, ["--task", "push-v3", "--object-region", "0:0.05,0:0.025,0"]).scenario.plain().validate()
    assert scene.region.high == (0.05, 0.025, 0.0)


def test_a_jitter_the_tasks_reset_rejects_is_drawn_again_and_a_scene_it_always_rejects_is_refused():
    """box-close keeps its box 0.25 m from the goal: at the table's shift the jitter of seed 10000015 breaks that,
    so that seed's jitter is drawn again (as Meta-World resamples); a box on the goal is refused by name."""
    from epg_lerobot.envs.metaworld_tasks import SceneRejected
    from epg_lerobot.envs.task_env import TaskEnv

    env = TaskEnv(TaskScenario("box-close-v3", (0.05, 0.025, 0.0)), render=False)
    try:
        first, drawn_again = env.scene_vector(10000015), env.reset(seed=10000015)[1]["object_pos"]
        assert not np.array_equal(first[:3], drawn_again) and np.abs(drawn_again - first[:3]).max() <= 0.02 + 1e-9
        assert np.linalg.norm(env._mw._target_pos[:2] - drawn_again[:2]) >= 0.25
        np.testing.assert_array_equal(env.reset(seed=3)[1]["object_pos"], env.scene_vector(3)[:3])  # accepted: the first draw
        env.next_scenario = env.scenario.at((0.0, 0.2, 0.0))
        with pytest.raises(
            SceneRejected, match=r"box-close-v3 rejects the scene of seed 3 \(offset \[0.0, 0.2, 0.0\]\) on 10 jitter draws"
        ):
            env.reset(seed=3)
    finally:
        env.close()


def test_a_policy_remembers_its_camera_and_a_run_through_another_is_refused(tmp_path, capsys):
    """A demo recorded through topview trains a policy that says so (stock lerobot-train's path too: the policy
    reads it from the dataset); epg-eval through the task's default camera is refused, naming the flag."""
    from epg_lerobot.cli.eval import main as eval_main
    from epg_lerobot.cli.record import main as record_main
    from epg_lerobot.cli.train import main as train_main
    from epg_lerobot.policies.loading import load_policy

    demo, bc = tmp_path / "demo", tmp_path / "bc"
    assert record_main(["--task", "reach-v3", "--camera", "topview", "--augment", "0", "--root", str(demo)]) == 0
    assert train_main(["--dataset.root", str(demo), "--steps", "2", "--output_dir", str(bc)]) == 0
    assert load_policy(bc).policy.config.camera == "topview"
    evaluate = ["--task", "reach-v3", "--policy.path", str(bc), "--episodes", "1", "--workers", "0"]
    assert eval_main([*evaluate, "--output_json", str(tmp_path / "a.json")]) == 2
    default = SceneFlags(task="reach-v3").plain().camera  # the camera sweep's choice (experiments/task_cameras.py)
    assert default != "topview"
    assert f"learnt from the topview camera's images, the env shows it {default}'s: pass --camera topview" in capsys.readouterr().err
    assert eval_main([*evaluate, "--camera", "topview", "--output_json", str(tmp_path / "b.json")]) == 0
