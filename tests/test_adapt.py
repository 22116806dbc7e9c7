"""epg-adapt end to end on the real door env, at a tiny size."""

import json
from pathlib import Path

import pytest
import torch

from epg_lerobot.cli.adapt import main
from epg_lerobot.policies.loading import load_policy

ROOT = Path(__file__).parents[1]
# fmt: off
TINY = [
    "--horizon", "30", "--epg.population", "2", "--epg.elites", "1", "--epg.episodes_per_individual", "1",
    "--eval_episodes", "2", "--workers", "0", "--epg.crossover.dagger_iterations", "1",
    "--epg.crossover.distill_steps", "5", "--epg.crossover.classifier_steps", "5", "--epg.ppo.epochs", "1",
    "--epg.ppo.value_epochs", "1", "--ppo.episodes", "2", "--ppo.epochs", "1", "--ppo.value_epochs", "1",
    "--es.population", "2", "--es.episodes_per_individual", "1",
    "--test_episodes", "2", "--policy.path", str(ROOT / "policies" / "door_bc"),
    "--curriculum.unsolved_start", "0",  # 30 steps never open the door: stay on the scenario asked for
    "--dataset.root", str(ROOT / "datasets" / "door_demo"),
]
# fmt: on


def run(out: Path, *extra: str) -> int:
    return main(["--door-offset", "0.05", "--output_dir", str(out), *TINY, *extra])


@pytest.fixture(scope="module")
def two_generations(tmp_path_factory):
    out = tmp_path_factory.mktemp("adapt") / "epg"
    assert run(out, "--generations", "2") == 0
    return out


def test_adapt_writes_every_output(two_generations):
    out = two_generations
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["generation"] for r in rows] == [-1, 0, 1]
    for key in (
        "env_steps",
        "eval_env_steps",
        "fitness_min",
        "fitness_mean",
        "fitness_max",
        "success_rate",
        "sigma",
        "action_distance",
        "best_fitness",
        "parent_fitness",
        "parent_kept",
        "elites",
        "wall_time",
    ):
        assert key in rows[-1], key
    assert rows[0]["env_steps"] == 0 and rows[1]["env_steps"] > 0
    # 30 steps never open the door: every fitness ties, the parent stays, and its validation is not run again
    assert all(r["parent_kept"] and r["eval_reused"] for r in rows[1:])
    assert rows[2]["eval_env_steps"] == rows[0]["eval_env_steps"] > 0
    assert all(r["action_distance"] == pytest.approx(0.15, rel=0.02) for r in rows[1:])
    assert (out / "success.png").stat().st_size > 1000
    test = json.loads((out / "test.json").read_text())
    assert test["split"] == "test" and test["episodes"] == 2 and 0 <= test["success_rate"] <= 1
    config = json.loads((out / "adapt_config.json").read_text())
    assert config["algo"] == "epg" and config["scenario"]["door_offset"] == "0.05,0.05,0.0"
    adapted = load_policy(out)
    assert adapted.meta["scenario"]["door_offset"] == [0.05, 0.05, 0.0]


def test_distilled_child_logs_the_crossover(tmp_path, capsys):
    out = tmp_path / "distill"
    # fmt: off
    flags = [
        "--epg.child", "distill", "--epg.population", "3", "--epg.elites", "2", "--epg.check_children", "1",
        "--epg.accept_episodes", "0",
    ]
    # fmt: on
    assert run(out, "--generations", "1", *flags) == 0
    assert "1/1 [" in capsys.readouterr().err  # with --generations the bar counts generations
    first, row = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    for key in ("distill_kl", "demo_nll", "lambda", "check_best", "check_average", "check_distill"):
        assert key in row, key
    assert row["demo_nll"] != 0 and row["lambda"] > 0  # the distilled child read the demo's frames (the only child that does)
    assert len(row["elites"]) == 2
    assert not row["eval_reused"] and row["eval_env_steps"] == 2 * first["eval_env_steps"]  # a new child: validated again
    assert not torch.equal(load_policy(out).policy.get_flat_params(), load_policy(ROOT / "policies" / "door_bc").policy.get_flat_params())


@pytest.mark.slow
def test_resume_gives_the_same_child_as_an_uninterrupted_run_and_refuses_other_flags(two_generations, tmp_path, capsys):
    out = tmp_path / "resumed"
    assert run(out, "--generations", "1") == 0
    before = (out / "metrics.jsonl").read_text()
    assert run(out, "--generations", "2", "--resume", "true", "--door-offset", "0.02") == 2  # another scenario: refused
    assert run(out, "--generations", "2", "--resume", "true", "--epg.population", "3") == 2
    assert (out / "metrics.jsonl").read_text() == before
    assert run(out, "--generations", "2", "--resume", "true") == 0  # more generations: the same run, continued
    torch.testing.assert_close(load_policy(out).policy.get_flat_params(), load_policy(two_generations).policy.get_flat_params())
    rows = [json.loads(line)["generation"] for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert rows == [-1, 0, 1]
    from epg_lerobot.runlog import read_run_log

    log, whole = read_run_log(out / "run.mcap"), read_run_log(two_generations / "run.mcap")  # one run, one log
    assert [m["generation"] for m in log.metrics] == [-1, 0, 1] and sorted(p.name for p in out.glob("*.mcap*")) == ["run.mcap"]
    assert whole.episodes and [e.info["seed"] for e in log.episodes] == [e.info["seed"] for e in whole.episodes]
    assert [e.info["episode"] for e in log.episodes] == list(range(len(whole.episodes)))
    errors = capsys.readouterr().err
    assert "--door_offset is '0.02,0.02,0.0' here but '0.05,0.05,0.0'" in errors and "--epg.population is 3 here but 2" in errors


@pytest.mark.parametrize("flags", [["--epg.child", "distill", "--epg.population", "3", "--epg.elites", "2"], ["--algo", "ppo"]])
def test_training_threads_change_nothing_learnt(flags, tmp_path):
    """The crossover (EPG) and the value fit (BC + PPO) on 2 torch threads: the same policy and value net bitwise."""
    from safetensors.torch import load_file

    runs = {}
    for threads in ("1", "2"):
        out = tmp_path / threads
        assert run(out, "--generations", "1", "--epg.accept_episodes", "0", "--train_threads", threads, *flags) == 0
        lines = (out / "metrics.jsonl").read_text().splitlines()
        rows = [{k: v for k, v in json.loads(line).items() if k != "wall_time"} for line in lines]
        runs[threads] = load_policy(out).policy.get_flat_params(), load_file(out / "checkpoint" / "value_net.safetensors"), rows
    (policy, value_net, rows), (policy2, value_net2, rows2) = runs["1"], runs["2"]
    assert torch.equal(policy, policy2) and rows == rows2
    assert value_net.keys() == value_net2.keys() and all(torch.equal(value_net[k], value_net2[k]) for k in value_net)
    if "distill" in flags:  # the child was trained
        assert not torch.equal(policy, load_policy(ROOT / "policies" / "door_bc").policy.get_flat_params())


@pytest.mark.parametrize("algo", ["ppo", "es", "bc"])
def test_baselines_run_behind_the_same_cli(algo, tmp_path):
    out = tmp_path / algo
    assert run(out, "--algo", algo, "--generations", "1") == 0
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert len(rows) == (1 if algo == "bc" else 2)
    assert (out / "pretrained_model" / "model.safetensors").exists()


# fmt: off
MOVED_DEMO = [
    "--algo", "moved_demo", "--door-region", "workspace", "--moved_demo.episodes", "2", "--moved_demo.steps", "5",
    "--eval_episodes", "2", "--test_episodes", "0", "--workers", "0", "--policy.path", str(ROOT / "policies" / "door_bc"),
    "--dataset.root", str(ROOT / "datasets" / "door_demo"),
]
# fmt: on


@pytest.mark.slow
def test_moved_demo_clones_the_demo_at_each_door_and_resumes_to_the_same_policy(tmp_path):
    whole, part = tmp_path / "whole", tmp_path / "part"
    assert main([*MOVED_DEMO, "--output_dir", str(whole), "--generations", "2"]) == 0
    assert main([*MOVED_DEMO, "--output_dir", str(part), "--generations", "1"]) == 0
    assert main([*MOVED_DEMO, "--output_dir", str(part), "--generations", "2", "--resume", "true"]) == 0

    def rows(out: Path) -> list[dict]:
        lines = (out / "metrics.jsonl").read_text().splitlines()
        return [{k: v for k, v in json.loads(line).items() if k != "wall_time"} for line in lines]

    first, second = rows(whole)[1:]
    assert first["demo_success"] == second["demo_success"] == 1.0  # the demo, moved, opens doors it never saw
    # every demo's steps are counted once, in its generation, and its frames are kept for the later ones
    assert first["demo_frames"] == first["env_steps"] > 0 and second["demo_frames"] == second["env_steps"] > first["env_steps"]
    assert rows(part) == rows(whole)  # resumed: the first generation's demos regenerated from their seeds, not counted again
    adapted = load_policy(whole).policy.get_flat_params()
    assert torch.equal(load_policy(part).policy.get_flat_params(), adapted)
    assert not torch.equal(adapted, load_policy(ROOT / "policies" / "door_bc").policy.get_flat_params())


def test_moved_demos_that_fail_are_left_out_with_a_warning(tmp_path, capsys):
    out = tmp_path / "short"  # 40 steps are too few for the demo, moved or not, to open the door
    assert main([*MOVED_DEMO, "--output_dir", str(out), "--generations", "1", "--horizon", "40"]) == 0
    assert "2 of 2 moved demos did not open their door and are left out" in capsys.readouterr().err
    row = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()][-1]
    assert row["demo_success"] == 0 and row["demo_frames"] == 0 and row["env_steps"] == 80  # their steps still count
    assert torch.equal(load_policy(out).policy.get_flat_params(), load_policy(ROOT / "policies" / "door_bc").policy.get_flat_params())


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--epg.elites", "5"], "between 1 and --epg.population"),
        (["--epg.sigma0", "-1"], "sigma0"),
        (["--epg.accept_margin", "-1"], "--epg.accept_margin must be > -1"),
        (["--image_size", "32"], "32x32"),
        (["--dataset.root", "/nonexistent/door"], "no LeRobotDataset"),
        (["--door-offset", "0.3"], "door workspace"),
        (["--door-offset", "abc"], "error: --door_offset: offset 'abc' is not a number"),
        (["--door-offset", "0.1,0.2"], "error: --door_offset: offset '0.1,0.2' must be one number"),
        (["--epg.population", "abc"], "error: --epg.population: Couldn't parse 'abc' into an int"),
        (["--train_threads", "-1"], "--train_threads must be >= 0"),
        (["--algo", "moved_demo", "--moved_demo.steps", "0"], "--moved_demo.steps must be >= 1"),
        (["--algo", "moved_demo", "--nproc", "2"], "--algo moved_demo runs the door demo in one process"),
        (["--algo", "moved_demo", "--dataset.root", "/nonexistent/door"], "no LeRobotDataset"),
        (["--stop_at_success", "1.5"], "--stop_at_success is a success rate in (0, 1]"),
        (["--stop_at_success", "0.9", "--env", "Swimmer-v5"], "--stop_at_success reads validation success"),
        (["--stop_generations", "0"], "--stop_generations must be >= 1"),
    ],
)
def test_bad_input_fails_before_any_rollout(extra, message, tmp_path, capsys):
    out = tmp_path / "bad"
    assert run(out, *extra) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1  # one line, no traceback
    assert not out.exists()


@pytest.mark.parametrize(
    "flags, keeps_best",
    [
        ([], True),  # one scene: the best-validated policy at it
        (["--task", "push-v3", "--object-offset", "0.05,0.025,0"], True),
        (["--door-region", "workspace"], False),  # 20 validation episodes over a region cannot see its weak cells
        (["--door-region", "workspace", "--curriculum.start", "0.2"], False),
        (["--env", "Swimmer-v5"], False),
        (["--door-region", "workspace", "--keep_best", "true"], True),
        (["--keep_best", "false"], False),
    ],
)
def test_keep_best_defaults_on_for_one_scene_only(flags, keeps_best):
    from epg_lerobot.cli import parse_config
    from epg_lerobot.cli.adapt import AdaptConfig

    cfg = parse_config(AdaptConfig, flags)
    cfg.validate()
    assert cfg.keep_best is keeps_best


def test_negative_values_need_no_equals_sign():
    from epg_lerobot.cli import parse_config
    from epg_lerobot.cli.adapt import AdaptConfig

    cfg = parse_config(AdaptConfig, ["--door-offset", "-0.05,0,0", "--door-angle", "-0.2", "--seed", "3"])
    assert cfg.scenario.door_offset == (-0.05, 0.0, 0.0) and cfg.scenario.door_angle == -0.2 and cfg.seed == 3


@pytest.mark.slow
def test_ctrl_c_before_the_first_checkpoint_says_so_and_leaves_a_readable_log(tmp_path):
    """A real SIGINT to a real epg-adapt after its starting evaluation, before generation 0 is done."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from epg_lerobot.runlog import read_run_log

    out = tmp_path / "cut"
    flags = [*TINY, "--horizon", "150", "--epg.population", "6", "--generations", "3"]
    command = [sys.executable, "-m", "epg_lerobot.cli.adapt", "--door-offset", "0.05", "--output_dir", str(out), *flags]
    process = subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "CI": "true"},
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # as a terminal's Ctrl-C, also under CI
    )
    deadline = time.time() + 240
    while not (out / "metrics.jsonl").exists():
        assert process.poll() is None and time.time() < deadline, "epg-adapt ended before its first evaluation"
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=240)
    assert process.returncode == 130, stderr[-3000:]  # once rc 1 in a clean CI run: the traceback says where SIGINT landed
    assert not (out / "checkpoint").exists()
    assert "there is no checkpoint to resume; rerun with --overwrite true" in stdout
    log = read_run_log(out / "run.mcap")
    assert not log.truncated and [m["generation"] for m in log.metrics] == [-1]


@pytest.mark.slow
def test_a_tie_goes_on_to_more_fresh_episodes_up_to_the_cap(tmp_path):
    """30 steps never open the door: child (a mutant: no elitism) and parent tie on every block, so with
    --epg.accept_cap 8 the acceptance test plays both blocks of 4 and keeps the parent; without it, one block."""
    rows = {}
    for cap in ("0", "8"):
        out = tmp_path / f"cap{cap}"
        assert run(out, "--generations", "1", "--epg.keep_parent", "false", "--epg.accept_cap", cap) == 0
        rows[cap] = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()][1]
    assert rows["8"]["accept_blocks"] == 2 and rows["8"]["accept_child_episodes"] == 8 and not rows["8"]["child_accepted"]
    assert "accept_blocks" not in rows["0"] and rows["0"]["accept_child_episodes"] <= 4


def test_a_run_stops_once_validation_holds_the_level_and_only_at_the_target():
    from epg_lerobot.adapt import success_held

    def rows(*rates, **extra):
        return [{"generation": g - 1, "success_rate": r, **extra} for g, r in enumerate(rates)]

    assert success_held(rows(0.35, 0.65, 0.95, 0.95), 0.9, 2)  # the main job's first four rows
    assert not success_held(rows(0.35, 0.65, 0.95), 0.9, 2), "one generation at 0.95 is not two"
    assert not success_held(rows(0.95, 0.95), 0.9, 2), "the starting policy's validation is not a generation's"
    assert not success_held(rows(0.35, 0.95, 0.85, 0.95), 0.9, 2)
    assert not success_held(rows(0.35, 0.95, 0.95, region_fraction=0.5), 0.9, 2), "a curriculum stage is not the target"
    assert success_held(rows(0.35, 0.95, 0.95, region_fraction=1.0), 0.9, 2)
    skipped = rows(0.35, 0.95, 0.95) + [{"generation": 2, "success_rate": 0.95, "evaluated": False}]
    assert not success_held(skipped, 0.9, 2), "the current policy was not validated"
    assert success_held(skipped + [{"generation": 3, "success_rate": 0.95}], 0.9, 3), "skipped rows are stepped over"
    assert not success_held(rows(0.35, 0.95, 0.95), None, 2)
