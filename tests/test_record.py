import json

import numpy as np
import pytest
import torch

from epg_lerobot.cli.record import RecordConfig, main, record
from epg_lerobot.datasets.record import DatasetError
from epg_lerobot.envs.renderer_id import RendererMismatchError
from epg_lerobot.sidecar import SIDECAR, check_dataset_renderer

REPO = "test/door_small"


def load(root):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(REPO, root=root)


def test_recorded_dataset_reloads_with_lerobot(small_dataset):
    ds = load(small_dataset)
    assert ds.num_episodes == 3
    episode_lengths = ds.meta.episodes["length"]
    assert len(set(episode_lengths)) == 1 and 60 <= episode_lengths[0] <= 150
    assert ds.num_frames == sum(episode_lengths)
    item = ds[0]
    assert item["observation.image"].shape == (3, 48, 48)
    assert item["observation.state"].shape == (4,) and item["action"].shape == (4,)
    assert item["task"] == "open the door"
    assert ds.meta.features["observation.state"]["names"] == ["hand_x", "hand_y", "hand_z", "gripper"]
    stats = ds.meta.stats
    assert stats["action"]["min"].min() >= -1.0 and stats["action"]["max"].max() <= 1.0
    assert stats["observation.image"]["mean"].shape == (3, 1, 1)
    last = ds[int(episode_lengths[0]) - 1]
    assert bool(last["next.success"]) and bool(last["next.done"]) and float(last["next.reward"]) == 1.0


def test_augmented_episodes_copy_images_with_noisy_actions(small_dataset):
    ds = load(small_dataset)
    length = int(ds.meta.episodes["length"][0])
    for step in (0, length // 2, length - 1):
        demo, copy1, copy2 = (ds[e * length + step] for e in range(3))
        assert not bool(demo["augmented"]) and bool(copy1["augmented"]) and bool(copy2["augmented"])
        assert torch.equal(demo["observation.image"], copy1["observation.image"])
        assert torch.equal(demo["observation.state"], copy2["observation.state"])
    actions = [torch.stack([ds[e * length + t]["action"] for t in range(length)]) for e in range(3)]
    assert not torch.allclose(actions[0], actions[1]) and not torch.allclose(actions[1], actions[2])
    noise = (actions[1] - actions[0])[:, :3]
    unclipped = actions[0][:, :3].abs() < 0.5
    assert 0.1 < noise[unclipped].std() < 0.3  # noise_std = 0.2
    kinds = [e["kind"] for e in json.loads((small_dataset / SIDECAR).read_text())["episodes"]]
    assert kinds == ["demo", "augmented", "augmented"]


def test_existing_dataset_is_never_overwritten_without_flag(small_dataset, capsys):
    before = sorted(p.stat().st_mtime_ns for p in small_dataset.rglob("*") if p.is_file())
    assert main(["--root", str(small_dataset), "--repo-id", REPO]) == 2
    assert "--overwrite" in capsys.readouterr().err
    after = sorted(p.stat().st_mtime_ns for p in small_dataset.rglob("*") if p.is_file())
    assert before == after


@pytest.mark.parametrize(
    "offset, message",
    [("0.3", "door workspace"), ("abc", "error: --door_offset: offset 'abc' is not a number"), ("0.1,0.2", "must be one number")],
)
def test_bad_scenario_fails_before_touching_anything(offset, message, tmp_path, capsys):
    root = tmp_path / "never"
    assert main(["--root", str(root), "--door-offset", offset]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not root.exists()


def test_a_root_that_is_a_file_is_one_line_and_left_alone(tmp_path, capsys):
    notes = tmp_path / "notes.txt"
    notes.write_text("keep me")
    for extra in ([], ["--overwrite", "true"], ["--resume", "true"]):
        assert main(["--root", str(notes), *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error:"), err
    assert notes.read_text() == "keep me"


def test_overwrite_refuses_a_folder_that_is_not_a_dataset(tmp_path):
    (tmp_path / "precious.txt").write_text("keep me")
    with pytest.raises(DatasetError, match="not a LeRobotDataset"):
        record(RecordConfig(root=str(tmp_path), overwrite=True))
    assert (tmp_path / "precious.txt").read_text() == "keep me"


def test_interrupted_recording_keeps_episodes_and_resumes(tmp_path, monkeypatch):
    import epg_lerobot.datasets.record as record_cli  # where epg-record takes it from when it runs

    root = tmp_path / "door_resume"
    calls = {"n": 0}
    real_augment = record_cli.augment_episode

    def interrupt_on_second_copy(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real_augment(*args, **kwargs)

    monkeypatch.setattr(record_cli, "augment_episode", interrupt_on_second_copy)
    cfg = dict(root=str(root), repo_id=REPO, augment=3)
    with pytest.raises(KeyboardInterrupt):
        record(RecordConfig(**cfg))
    assert load(root).num_episodes == 2  # the demo and its first copy survived
    monkeypatch.setattr(record_cli, "augment_episode", real_augment)
    record(RecordConfig(**cfg, resume=True))
    resumed = load(root)
    assert resumed.num_episodes == 4
    fresh_root = tmp_path / "door_fresh"
    record(RecordConfig(root=str(fresh_root), repo_id=REPO, augment=3))
    fresh = load(fresh_root)
    np.testing.assert_array_equal(np.stack(resumed.hf_dataset["action"]), np.stack(fresh.hf_dataset["action"]))


def test_dataset_from_another_renderer_is_refused(small_dataset, tmp_path):
    import shutil

    copy = tmp_path / "old_look"
    shutil.copytree(small_dataset, copy)
    sidecar = json.loads((copy / SIDECAR).read_text())
    sidecar["renderer"] = "metaworld-default-480"
    (copy / SIDECAR).write_text(json.dumps(sidecar))
    with pytest.raises(RendererMismatchError, match="Re-record"):
        check_dataset_renderer(copy)
    check_dataset_renderer(small_dataset)


@pytest.mark.slow
def test_a_real_ctrl_c_leaves_a_dataset_that_resumes_to_the_uninterrupted_stats(tmp_path):
    """SIGINT to a real epg-record at several points of a recording; every cut exits 130 and reloads, and
    after --resume the normalisation stats equal those of a recording never interrupted."""
    import os
    import signal
    import subprocess
    import sys
    import time

    flags = ["--repo_id", REPO, "--augment", "9"]
    fresh = tmp_path / "fresh"
    assert main(["--root", str(fresh), *flags]) == 0
    expected = json.loads((fresh / "meta" / "stats.json").read_text())

    def saved(root) -> int:
        try:
            return json.loads((root / "meta" / "info.json").read_text())["total_episodes"]
        except (FileNotFoundError, json.JSONDecodeError, KeyError):  # not written yet, or being written
            return 0

    cuts = 0
    for after, delay in ((1, 0.0), (3, 0.05), (5, 0.12)):  # after this many saved episodes, mid-episode or mid-save
        root = tmp_path / f"cut{after}"
        command = [sys.executable, "-m", "epg_lerobot.cli.record", "--root", str(root), *flags]
        process = subprocess.Popen(  # SIGINT as a terminal delivers it: a shell's background job (CI) would inherit it ignored
            command,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "CI": "true"},
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        )
        deadline = time.time() + 120
        while saved(root) < after:
            assert process.poll() is None and time.time() < deadline, f"epg-record ended before {after} episodes"
            time.sleep(0.01)
        time.sleep(delay)
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=120)
        if process.returncode == 0:  # it finished before the signal came: nothing to resume
            continue
        assert process.returncode == 130, stderr[-2000:]
        cuts += 1
        assert "KeyError" not in stderr and stderr.strip().splitlines()[-1] == "interrupted: finished work was saved"
        assert "torchcodec" not in stderr  # no FFmpeg traceback on every recording: the decoder is named
        assert after <= load(root).num_episodes < 10
        assert main(["--root", str(root), *flags, "--resume", "true"]) == 0
        stats = json.loads((root / "meta" / "stats.json").read_text())
        assert stats.keys() == expected.keys()
        for key in expected:  # equal up to the float precision stats.json is stored with (a resume reads it back)
            assert stats[key]["count"] == expected[key]["count"], f"{key} after a cut after {after} episodes"
            for name in ("min", "max", "mean", "std"):
                np.testing.assert_allclose(
                    stats[key][name], expected[key][name], rtol=1e-6, atol=1e-9, err_msg=f"{key}.{name}, cut after {after} episodes"
                )
    assert cuts == 3  # every signal came mid-recording


def test_the_moved_demo_opens_each_episodes_own_door_and_is_a_demo_source_itself(small_dataset, tmp_path):
    from epg_lerobot.datasets.moved_demo import load_demo_path
    from epg_lerobot.envs.scenario import DoorScenario

    root, region = tmp_path / "moved", "0.1:0.15,0.08:0.12,0"  # the far corner: BC and every EPG design so far at 0%
    assert main(["--root", str(root), "--repo-id", REPO, "--moved_demo", str(small_dataset), "--door-region", region,
                 "--episodes", "2", "--augment", "0", "--seed", "7"]) == 0  # fmt: skip
    ds = load(root)
    assert ds.num_episodes == 2
    sidecar = json.loads((root / SIDECAR).read_text())
    assert sidecar["moved_demo"] == str(small_dataset) and [e["demo_seed"] for e in sidecar["episodes"]] == [7, 8]
    scenario = DoorScenario(**sidecar["scenario"])
    source = load_demo_path(small_dataset, REPO)
    ends = np.cumsum(ds.meta.episodes["length"]) - 1
    for episode, seed in enumerate((7, 8)):
        door = scenario.door_pos_of(seed)
        assert scenario.region.contains(tuple(door - source.object_pos))  # the door its seed drew from the region
        assert bool(ds[int(ends[episode])]["next.success"])  # opened, where the unmoved demo's door is 5-14 cm away
    moved = load_demo_path(root, REPO)  # a moved-demo dataset is a demo source too: its first demo, its own door
    assert np.allclose(moved.object_pos, scenario.door_pos_of(7))
    first_hand = np.stack([ds[i]["observation.state"].numpy()[:3] for i in range(int(ends[0]) + 1)])
    assert np.allclose(moved.hand, first_hand, atol=1e-6)
    assert not np.allclose(moved.hand[-1], source.hand[-1], atol=0.03)  # it went where its door was


def test_moved_demo_sources_are_checked_before_anything_is_written(small_dataset, tmp_path, capsys):
    assert main(["--root", str(small_dataset), "--moved_demo", str(small_dataset), "--overwrite", "true"]) == 2
    assert "is --root itself" in capsys.readouterr().err
    assert load(small_dataset).num_episodes == 3  # left alone
    root = tmp_path / "moved"
    assert main(["--root", str(root), "--moved_demo", str(tmp_path / "nowhere")]) == 2
    assert "no LeRobotDataset at" in capsys.readouterr().err and not root.exists()


def test_a_moved_demo_that_does_not_open_its_door_stops_with_the_door_named(small_dataset, tmp_path, capsys):
    root = tmp_path / "moved"  # 40 steps are too few for any demonstrator to open the door
    assert main(["--root", str(root), "--repo-id", REPO, "--moved_demo", str(small_dataset), "--horizon", "40", "--augment", "0"]) == 2
    err = capsys.readouterr().err
    assert "moved, did not open the door at [0.1, 0.95, 0.15] (seed 0)" in err and "--door-region" in err


def test_skip_failed_demos_leaves_a_failing_door_out_and_resumes_past_it(small_dataset, tmp_path, capsys):
    root, fresh = tmp_path / "moved", tmp_path / "fresh"
    flags = [
        "--repo-id",
        REPO,
        "--moved_demo",
        str(small_dataset),
        "--door-region",
        "workspace",
        "--seed",
        "84",
        "--episodes",
        "2",
        "--augment",
        "1",
    ]
    assert main(["--root", str(root), *flags]) == 2  # seed 85 draws a door the moved demo does not open: it stops there
    assert "(seed 85)" in capsys.readouterr().err and load(root).num_episodes == 2  # seed 84's demo and copy kept
    assert main(["--root", str(root), *flags, "--resume", "true", "--skip_failed_demos", "true"]) == 0
    assert "skipped: the demo of" in capsys.readouterr().err
    assert main(["--root", str(fresh), *flags, "--skip_failed_demos", "true"]) == 0
    for out in (root, fresh):
        sidecar = json.loads((out / SIDECAR).read_text())
        assert [e["demo_seed"] for e in sidecar["episodes"]] == [84, 84, 86, 86] and sidecar["skipped_demo_seeds"] == [85]
        ds = load(out)
        ends = np.cumsum(ds.meta.episodes["length"]) - 1
        assert ds.num_episodes == 4 and all(bool(ds[int(end)]["next.success"]) for end in ends)
    actions = [np.stack(load(out).hf_dataset["action"]) for out in (root, fresh)]
    np.testing.assert_array_equal(*actions)  # resumed past the failure: the recording made with the flag from the start
