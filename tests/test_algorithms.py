"""The contract every --algo keeps with the runner: the registry serves exactly the --algo names, each runs two
tiny generations with the runner's row keys, a run resumed after one generation equals the uninterrupted one,
and each algorithm's own bad flag is refused naming it before anything is written."""

import json
from pathlib import Path
from typing import get_args

import pytest
from safetensors.torch import load_file
from test_adapt import run

from epg_lerobot.algorithms import ALGORITHMS
from epg_lerobot.configs.adapt import Algo
from epg_lerobot.learning.metrics import FITNESS_KEYS, RUNNER_KEYS

ROW_KEYS = set(RUNNER_KEYS)
LEARNING_ROW_KEYS = ROW_KEYS | set(FITNESS_KEYS)
FLAGS = {"moved_demo": ["--moved_demo.episodes", "2", "--moved_demo.steps", "5"]}
BAD_FLAG = {
    "epg": (["--epg.population", "1"], "--epg.population must be >= 2"),
    "ppo": (["--ppo.episodes", "0"], "--ppo.episodes must be >= 1"),
    "es": (["--es.population", "3"], "--es.population must be even"),
    "moved_demo": (["--moved_demo.steps", "0"], "--moved_demo.steps must be >= 1"),
    "bc": (["--env", "Swimmer-v5"], "--algo bc needs a BC policy"),
}


def test_the_registry_serves_every_algo_name():
    assert set(ALGORITHMS) | {"bc"} == set(get_args(Algo)) and "bc" not in ALGORITHMS  # bc only evaluates
    assert set(BAD_FLAG) == set(get_args(Algo))


@pytest.mark.parametrize("algo", get_args(Algo))
def test_each_algorithms_bad_flag_is_refused_before_anything_is_written(algo, tmp_path, capsys):
    flags, message = BAD_FLAG[algo]
    assert run(tmp_path / "out", "--algo", algo, *flags) == 2
    assert message in capsys.readouterr().err and not (tmp_path / "out").exists()


def outcome(out: Path) -> tuple[list[dict], dict]:
    rows = [{k: v for k, v in json.loads(line).items() if k != "wall_time"} for line in (out / "metrics.jsonl").read_text().splitlines()]
    return rows, load_file(out / "pretrained_model" / "model.safetensors")


@pytest.mark.slow
@pytest.mark.parametrize("algo", get_args(Algo))
def test_every_algo_runs_two_generations_and_resumes_to_the_same_result(algo, tmp_path):
    whole, part = tmp_path / "whole", tmp_path / "part"
    flags = ["--algo", algo, "--test_episodes", "0", *FLAGS.get(algo, [])]
    assert run(whole, *flags, "--generations", "2") == 0
    rows = [json.loads(line) for line in (whole / "metrics.jsonl").read_text().splitlines()]
    if algo == "bc":  # the BC policy is only evaluated
        assert [r["generation"] for r in rows] == [-1] and ROW_KEYS <= set(rows[0])
        return
    assert [r["generation"] for r in rows] == [-1, 0, 1] and ROW_KEYS <= set(rows[0])
    assert all(LEARNING_ROW_KEYS <= set(r) for r in rows[1:]) and rows[-1]["env_steps"] > 0
    assert run(part, *flags, "--generations", "1") == 0
    assert run(part, *flags, "--generations", "2", "--resume", "true") == 0
    (rows_whole, weights_whole), (rows_part, weights_part) = outcome(whole), outcome(part)
    assert rows_part == rows_whole
    assert weights_part.keys() == weights_whole.keys() and all((weights_part[k] == weights_whole[k]).all() for k in weights_whole)
