"""What the logs say is what happened: run.mcap names each episode's true individual, keeps every finished
generation's metrics through a kill -9, and bad input is refused before anything is written."""

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from epg_lerobot.cli.adapt import main as adapt
from epg_lerobot.runlog import read_run_log

ROOT = Path(__file__).parents[1]
POLICY, DEMO = str(ROOT / "policies" / "door_bc"), str(ROOT / "datasets" / "door_demo")
# Reacher at a small size: 50-step episodes, no racing (no known return bound), mutants in one rollout call
GYM = ["--env", "Reacher-v5", "--workers", "0", "--eval_episodes", "2", "--test_episodes", "0", "--epg.population", "6"]


def rows_of(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]


def episodes_by_generation(log_path: Path) -> dict[int, list[dict]]:
    by_generation: dict[int, list[dict]] = {}
    for episode in read_run_log(log_path).episodes:
        by_generation.setdefault(episode.info["generation"], []).append(episode.info)
    return by_generation


def check_logged_elites(out: Path, k: int) -> None:
    """Each generation's logged episodes are its elites' K episodes, named by population index, and their
    mean return is the elite fitness the metrics report."""
    logged = episodes_by_generation(out / "run.mcap")
    for row in rows_of(out)[1:]:
        episodes = logged[row["generation"]]
        assert sorted({e["individual"] for e in episodes}) == sorted(row["elites"])
        assert len(episodes) == k * len(row["elites"])
        best = [e["return"] for e in episodes if e["individual"] == row["elites"][0]]
        assert np.mean(best) == pytest.approx(row["best_fitness"], abs=1e-5)
        assert all(e["kind"] == "elite" and e["parent"] == (e["individual"] == 0) for e in episodes)


@pytest.fixture(scope="module")
def reacher_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("integrity") / "reacher"
    assert adapt([*GYM, "--generations", "3", "--output_dir", str(out)]) == 0
    return out


def test_a_gym_log_names_the_elites_episodes_by_population_index(reacher_run):
    check_logged_elites(reacher_run, k=2)
    assert any(row["elites"] != [0] for row in rows_of(reacher_run)[1:])  # a mutant won somewhere: the index is tested


def test_a_gym_log_of_every_episode_gives_the_populations_fitness(tmp_path):
    out = tmp_path / "all"
    assert adapt([*GYM, "--generations", "2", "--log_episodes", "all", "--output_dir", str(out)]) == 0
    logged = episodes_by_generation(out / "run.mcap")
    for row in rows_of(out)[1:]:
        episodes = logged[row["generation"]]
        fitness = [np.mean([e["return"] for e in episodes if e["individual"] == i]) for i in range(6)]
        assert min(fitness) == pytest.approx(row["fitness_min"], abs=1e-5)
        assert max(fitness) == pytest.approx(row["fitness_max"], abs=1e-5)
        assert np.mean(fitness) == pytest.approx(row["fitness_mean"], abs=1e-5)
        assert {e["kind"] for e in episodes if e["individual"] in row["elites"]} == {"elite"}
        assert {e["kind"] for e in episodes if e["individual"] not in row["elites"]} == {"individual"}


@pytest.mark.slow
@pytest.mark.parametrize("group", [1, 2, 0])
def test_a_door_log_names_the_elites_episodes_when_racing_in_groups(group, tmp_path):
    """Racing runs the mutants group by group, each group in its own rollout calls: the log still holds the
    elite's own two episodes (a tag by position within a call named other mutants' episodes, or none)."""
    out = tmp_path / f"group{group}"
    flags = ["--door-offset", "0.05", "--policy.path", POLICY, "--dataset.root", DEMO, "--workers", "0", "--eval_episodes", "1"]
    flags += ["--test_episodes", "0", "--epg.population", "6", "--epg.race_group", str(group), "--generations", "2"]
    assert adapt([*flags, "--output_dir", str(out)]) == 0
    check_logged_elites(out, k=2)


@pytest.mark.slow
def test_a_kill_9_keeps_every_finished_generations_metrics_in_the_log(tmp_path):
    """kill -9 during generation 2, then --resume: the log's /metrics are metrics.jsonl's rows, all of them
    (the writer flushes a generation's chunk when its row is written)."""
    out = tmp_path / "killed"
    command = [sys.executable, "-m", "epg_lerobot.cli.adapt", *GYM, "--epg.population", "24", "--output_dir", str(out)]
    process = subprocess.Popen([*command, "--generations", "5"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while not ((out / "metrics.jsonl").exists() and len(rows_of(out)) >= 3):  # the start, generations 0 and 1
        assert process.poll() is None and time.time() < deadline, "the run ended before generation 1 was written"
        time.sleep(0.01)
    process.send_signal(signal.SIGKILL)
    process.wait()
    before = read_run_log(out / "run.mcap")
    assert [m["generation"] for m in before.metrics][:3] == [-1, 0, 1]
    assert subprocess.run([*command, "--generations", "5", "--resume", "true"], capture_output=True).returncode == 0
    assert read_run_log(out / "run.mcap").metrics == rows_of(out)
    assert [r["generation"] for r in rows_of(out)] == [-1, 0, 1, 2, 3, 4]


def test_a_kill_between_the_checkpoint_swaps_two_renames_still_resumes(tmp_path):
    """The checkpoint swap is two renames (old aside, new in place); a kill between them leaves only the new
    one, as checkpoint.tmp: --resume takes it and ends with the uninterrupted run's rows."""
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert adapt([*GYM, "--generations", "2", "--output_dir", str(whole)]) == 0
    assert adapt([*GYM, "--generations", "1", "--output_dir", str(cut)]) == 0
    (cut / "checkpoint").rename(cut / "checkpoint.tmp")  # what such a kill leaves
    assert adapt([*GYM, "--generations", "2", "--resume", "true", "--output_dir", str(cut)]) == 0
    without_time = [[{k: v for k, v in r.items() if k != "wall_time"} for r in rows_of(run)] for run in (whole, cut)]
    assert without_time[0] == without_time[1] and not (cut / "checkpoint.tmp").exists()


def test_a_budget_smaller_than_a_generation_is_said(tmp_path, capsys):
    out = tmp_path / "budget"
    assert adapt([*GYM, "--env_steps", "100", "--output_dir", str(out)]) == 0
    rows = rows_of(out)
    assert len(rows) == 2 and rows[-1]["env_steps"] > 100  # one generation, run to its end
    assert (
        f"(--env_steps 100: the last generation is not cut short and ran {rows[-1]['env_steps'] - 100} past it)" in capsys.readouterr().out
    )


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--epg.sigma0", "nan"], "--epg.sigma0 must be a finite number, got nan"),
        (["--epg.action_distance", "nan"], "--epg.action_distance must be a finite number, got nan"),
        (["--epg.ppo.lr", "inf"], "--epg.ppo.lr must be a finite number, got inf"),
        (["--door-offset", "nan"], "--door_offset must be a finite number"),
        (["--env_steps", "-5"], "--env_steps must be >= 1, got -5"),
        (["--eval_every", "0"], "--eval_every must be >= 1, got 0"),
        (["--epg.ppo.epochs", "0"], "--epg.ppo.epochs must be >= 1"),
    ],
)
def test_bad_numbers_are_refused_by_flag_before_anything_is_written(extra, message, tmp_path, capsys):
    out = tmp_path / "bad"
    assert adapt(["--output_dir", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


CLI_MODULES = ["adapt", "train", "eval", "record", "view"]


@pytest.mark.parametrize("cli", CLI_MODULES)
def test_help_and_flag_errors_import_no_torch(cli):
    """What takes a CLI seconds to start is torch (and LeRobot, which imports it): --help and a bad flag need neither."""
    probe = (
        f"import sys\nfrom epg_lerobot.cli.{cli} import main\n"
        "for argv in (['--help'], ['--seed', 'abc']):\n"
        "    try:\n        main(argv)\n    except SystemExit:\n        pass\n"
        "print('torch' in sys.modules)"
    )
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT)
    assert result.stdout.strip().splitlines()[-1] == "False", result.stderr[-2000:]


def test_the_output_dir_is_checked_before_the_policy_loads(tmp_path, capsys):
    out = tmp_path / "taken"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert adapt(["--output_dir", str(out), "--policy.path", str(tmp_path / "no_policy")]) == 2
    assert "already exists" in capsys.readouterr().err  # not the missing policy: the output dir comes first


def test_a_second_run_into_a_locked_output_dir_stops_at_once(tmp_path, capsys):
    from epg_lerobot.run_dir import output_dir_lock

    out = tmp_path / "busy"
    with output_dir_lock(out, "epg-adapt run"):
        assert adapt([*GYM, "--generations", "1", "--output_dir", str(out)]) == 2
        assert f"{out} is in use by another epg-adapt run (pid {os.getpid()})" in capsys.readouterr().err
        assert [p.name for p in out.iterdir()] == [".lock"]
    assert not out.exists()  # a lock that guarded nothing leaves nothing behind


def write_dataset(root: Path, actions: np.ndarray, action_shape: tuple[int, ...] = (4,)) -> Path:
    """A real LeRobotDataset of one episode with the given actions (and door-env images and states)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from epg_lerobot.datasets.record import dataset_features

    features = dataset_features(48, video=False)
    features["action"] = {**features["action"], "shape": action_shape, "names": None}
    dataset = LeRobotDataset.create("test/bad", fps=80, features=features, root=root, use_videos=False)
    for action in actions:
        frame = {key: np.zeros(f["shape"], np.float32 if f["dtype"] == "float32" else bool) for key, f in features.items()}
        frame["observation.image"] = np.zeros((48, 48, 3), np.uint8)
        dataset.add_frame({**frame, "action": action.astype(np.float32), "task": "open the door"})
    dataset.save_episode()
    dataset.finalize()
    return root


@pytest.mark.parametrize(
    "actions, shape, message",
    [
        (np.zeros((3, 3)), (3,), "feature 'action' has shape (3,), but the door env takes (4,)"),
        (np.array([[0, 0, 0, 0], [0, np.nan, 0, 0], [np.nan] * 4], dtype=float), (4,), "'action' is not finite"),
    ],
)
def test_epg_train_refuses_a_dataset_the_door_env_cannot_pair_with_and_writes_nothing(actions, shape, message, tmp_path, capsys):
    from epg_lerobot.cli.train import main as train

    root = write_dataset(tmp_path / "data", actions, shape)
    out = tmp_path / "bc"
    assert train(["--dataset.root", str(root), "--dataset.repo_id", "test/bad", "--output_dir", str(out), "--steps", "5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert message in err[-1] and "Traceback" not in "\n".join(err)
    if np.isnan(actions).any():
        assert "in episode 0, frame 1 (the first of 2 such frames)" in err[-1]
    assert not out.exists()


def test_an_image_shift_beyond_its_bound_is_refused_by_epg_train_and_by_lerobots_config(tmp_path, capsys):
    from epg_lerobot.cli.train import main as train
    from epg_lerobot.policies.epg_gaussian.configuration_epg_gaussian import EPGGaussianConfig

    assert train(["--policy.shift_augment", "9", "--output_dir", str(tmp_path / "bc")]) == 2
    assert "--policy.shift_augment must be in [0, 8] pixels, got 9" in capsys.readouterr().err
    with pytest.raises(ValueError, match="shift_augment must be in"):
        EPGGaussianConfig(shift_augment=-1)  # what lerobot-train --policy.shift_augment=-1 builds
    assert not (tmp_path / "bc").exists()


def test_policy_configs_without_a_type_or_features_name_their_config_json(tmp_path):
    import shutil

    from epg_lerobot.policies.loading import PolicyLoadError, load_policy

    for dropped, message in ((("type",), "has no 'type' field"), (("input_features", "output_features"), "needs a camera image")):
        policy = tmp_path / "_".join(dropped)
        shutil.copytree(ROOT / "policies" / "door_bc" / "pretrained_model", policy)
        config = json.loads((policy / "config.json").read_text())
        (policy / "config.json").write_text(json.dumps({k: v for k, v in config.items() if k not in dropped}))
        with pytest.raises(PolicyLoadError, match=message) as err:
            load_policy(policy)
        assert str(policy / "config.json") in str(err.value)


def test_loading_a_policy_leaves_no_temporary_file(tmp_path):
    from epg_lerobot.policies.loading import load_policy

    before = set(os.listdir(tempfile.gettempdir()))
    load_policy(ROOT / "policies" / "door_bc")
    load_policy(ROOT / "policies" / "door_bc")
    assert set(os.listdir(tempfile.gettempdir())) - before == set()


def test_a_resumed_recording_writes_no_third_party_bars_into_a_log(small_dataset, tmp_path):
    import shutil

    root = tmp_path / "resumed"
    shutil.copytree(small_dataset, root)
    command = [sys.executable, "-m", "epg_lerobot.cli.record", "--root", str(root), "--repo_id", "test/door_small"]
    result = subprocess.run(
        [*command, "--augment", "2", "--noise-std", "0.2", "--episodes", "2", "--resume", "true"], capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert "Map" not in result.stderr and len(result.stderr) < 2000


def test_ctrl_c_in_epg_view_says_the_viewer_stopped_not_that_work_was_saved(reacher_run):
    command = [sys.executable, "-m", "epg_lerobot.cli.view", str(reacher_run / "run.mcap"), "--port", "8231"]
    process = subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # as a terminal's Ctrl-C, also under CI
    )
    while "epg-view:" not in (line := process.stdout.readline()):  # serving once it says so
        assert line, "epg-view ended before serving"
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130
    assert "interrupted: viewer stopped" in err and "saved" not in err


def test_a_run_killed_before_its_first_checkpoint_can_be_overwritten(tmp_path):
    """epg-train and epg-adapt killed right after writing their config leave only it (and a log): --overwrite
    takes that folder, which is theirs, and still refuses a folder of anything else."""
    from epg_lerobot.adapt import CONFIG, RUN_MARKERS
    from epg_lerobot.bc import OUTPUT_MARKERS, TRAIN_CONFIG
    from epg_lerobot.run_dir import clear_output_dir

    for config, markers in ((TRAIN_CONFIG, OUTPUT_MARKERS), (CONFIG, RUN_MARKERS)):
        out = tmp_path / config
        out.mkdir()
        (out / config).write_text("{}")
        (out / "train_log.jsonl").write_text("")
        clear_output_dir(out, True, markers, "a run")
        assert not any(out.iterdir())
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="does not look like"):
        clear_output_dir(other, True, OUTPUT_MARKERS, "an epg-train output")


def test_ctrl_c_while_a_record_is_written_takes_effect_once_it_is_written(tmp_path):
    """A SIGINT inside `interrupts_deferred` (a metrics row and its run-log chunk, a dataset episode) lets the
    body finish, then raises KeyboardInterrupt; outside it, SIGINT interrupts at once as before."""
    from epg_lerobot.run_dir import interrupts_deferred

    # as a terminal's Ctrl-C: a shell that starts the suite in the background hands it SIGINT ignored
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        written = []
        with pytest.raises(KeyboardInterrupt):
            with interrupts_deferred():
                signal.raise_signal(signal.SIGINT)
                time.sleep(0.05)  # the handler has run by now; a default one would have raised already
                written.append("row")
        assert written == ["row"]
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
            time.sleep(1)
    finally:
        signal.signal(signal.SIGINT, inherited)
