"""Distributed EPG: real 2-process gloo runs under torchrun, compared with one process."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
import torch

from epg_lerobot.cli.adapt import main
from epg_lerobot.policies.loading import load_policy
from epg_lerobot.runlog.reader import read_run_log

ROOT = Path(__file__).parents[1]
# dense reward: returns differ between episodes, so PPO, the classifier weights and distillation all act
# fmt: off
TINY = [
    "--door-offset", "0.05", "--reward", "dense", "--horizon", "30", "--epg.population", "4", "--epg.elites", "2",
    "--epg.episodes_per_individual", "2", "--epg.sigma0", "0.01", "--eval_episodes", "3", "--workers", "0",
    "--epg.crossover.dagger_iterations", "2", "--epg.crossover.distill_steps", "20",
    "--epg.crossover.classifier_steps", "20", "--epg.ppo.epochs", "2", "--epg.ppo.value_epochs", "2",
    "--epg.child", "distill", "--test_episodes", "3", "--epg.fitness_actions", "sample",
    "--epg.optimal_mutation", "true", "--policy.path", str(ROOT / "policies" / "door_bc"),
    "--dataset.root", str(ROOT / "datasets" / "door_demo"),
    "--keep_best", "false",  # the last child: 30 steps open no door, so the best validation is the start's
]
# fmt: on


def metrics(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]


@pytest.mark.slow
def test_two_ranks_give_the_single_process_child(tmp_path):
    single, double = tmp_path / "one", tmp_path / "two"
    assert main([*TINY, "--generations", "2", "--output_dir", str(single)]) == 0
    assert main([*TINY, "--generations", "2", "--output_dir", str(double), "--nproc", "2"]) == 0
    child_1, child_2 = (load_policy(out).policy.get_flat_params() for out in (single, double))
    start = load_policy(ROOT / "policies" / "door_bc").policy.get_flat_params()
    assert (child_1 - start).abs().max() > 1e-2  # the generations did move the policy...
    torch.testing.assert_close(child_2, child_1, atol=1e-4, rtol=0)  # ...and both runs moved it the same way
    rows_1, rows_2 = metrics(single), metrics(double)
    assert rows_2[1]["fitness_mean"] == rows_1[1]["fitness_mean"]  # the first population's episodes are identical
    assert rows_2[2]["fitness_mean"] == pytest.approx(rows_1[2]["fitness_mean"], rel=1e-5)
    assert [r["env_steps"] for r in rows_2] == [r["env_steps"] for r in rows_1]
    assert json.loads((double / "adapt_config.json").read_text())["world_size"] == 2
    assert not list(double.glob("rank*")) and (double / "checkpoint" / "state.json").exists()


def rank_process(launcher: psutil.Process, rank: int) -> psutil.Process | None:
    for child in launcher.children(recursive=True):
        try:
            if child.environ().get("RANK") == str(rank):
                return child
        except psutil.Error:
            continue
    return None


@pytest.mark.slow
def test_a_dead_rank_stops_the_run_clearly_and_resume_continues(tmp_path):
    out = tmp_path / "run"
    command = [sys.executable, "-m", "epg_lerobot.cli.adapt", *TINY, "--generations", "8", "--output_dir", str(out), "--nproc", "2"]
    launcher = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env={**os.environ, "CI": "true"})
    deadline = time.time() + 240
    while not (out / "checkpoint" / "state.json").exists():
        assert launcher.poll() is None and time.time() < deadline, "the run ended before its first checkpoint"
        time.sleep(0.2)
    victim = rank_process(psutil.Process(launcher.pid), 1)
    assert victim is not None
    victim.send_signal(signal.SIGKILL)
    _, stderr = launcher.communicate(timeout=240)
    assert launcher.returncode == 2
    assert "rerun with --resume true" in stderr
    state = json.loads((out / "checkpoint" / "state.json").read_text())
    assert 1 <= state["generation"] < 8
    log = read_run_log(out / "run.mcap")  # rank 0 closed its log readable
    assert not log.truncated and len(log.metrics) >= 2 and log.episodes

    assert main([*TINY, "--generations", "8", "--output_dir", str(out), "--nproc", "2", "--resume", "true"]) == 0
    assert [r["generation"] for r in metrics(out)] == list(range(-1, 8))
    assert [m["generation"] for m in read_run_log(out / "run.mcap").metrics] == list(range(-1, 8))  # the log continued, no repeats


def test_a_lost_rank_is_named_by_the_address_gloo_reports():
    from epg_lerobot.distributed import Ranks

    ranks = Ranks(0, 3, ("node 0 (10.77.0.1)", "node 1 (10.77.0.2)", "node 2 (10.77.0.3)"))
    lost = ranks.lost_peers("[pair.cc:538] Read error [10.77.0.2]:12451: Connection reset by peer")
    assert lost == "rank 1/3 on node 1 (10.77.0.2)"
    assert ranks.lost_peers("timed out") == "rank 1/3 on node 1 (10.77.0.2), rank 2/3 on node 2 (10.77.0.3)"  # no address: all others


@pytest.mark.slow
@pytest.mark.skipif(os.geteuid() != 0 or shutil.which("ip") is None, reason="two network namespaces need root and iproute2")
def test_two_nodes_in_two_network_namespaces_equal_two_ranks_on_one_host_and_survive_a_lost_node(tmp_path):
    """benchmarks/bench_two_nodes.py: 2 nodes x 1 rank over a veth pair give bitwise the rows and weights of
    1 node x 2 ranks; node B killed whole stops node A with a line naming node B, and --resume true on both
    nodes ends with the uninterrupted run's rows and weights."""
    script = ROOT / "benchmarks" / "bench_two_nodes.py"
    done = subprocess.run(
        [sys.executable, str(script), "--generations", "2", "--lose-node", "--work", str(tmp_path)], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads((ROOT / "outputs" / "bench" / "two_nodes.json").read_text())
    assert report["rows_equal_to_one_host"] and report["weights_equal_to_one_host"]
    assert report["max_difference_to_one_process"] < 1e-4
    lost = report["lost_node"]
    assert lost["survivor_exit_code"] != 0 and lost["survivor_stopped_after_s"] < 60
    assert "lost rank 1/2 on node 1 (10.77.0.2)" in lost["survivor_error"] and "--resume true" in lost["survivor_error"]
    assert lost["rows_equal_to_uninterrupted"] and lost["weights_equal_to_uninterrupted"]
    assert not [ns for ns in subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout.split() if ns.startswith("epg")]
