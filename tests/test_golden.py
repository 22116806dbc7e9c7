"""Golden runs: a tiny seeded door run and a tiny Gym run must give the stored metrics rows (wall time
aside), test report and weight hashes, bitwise. A change meant to keep results (a move, a refactor) keeps
them; one meant to change results regenerates them, and says so in its commit:

    MUJOCO_GL=egl .venv/bin/python tests/test_golden.py      # rewrites tests/golden/*.json
"""

import hashlib
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
GOLDEN = Path(__file__).parent / "golden"
# fmt: off
RUNS = {
    "door": [
        "--door-offset", "0.05", "--policy.path", str(ROOT / "policies" / "door_bc"),
        "--dataset.root", str(ROOT / "datasets" / "door_demo"), "--epg.population", "6", "--generations", "2",
        "--eval_episodes", "2", "--test_episodes", "2", "--workers", "0", "--seed", "1",
        "--curriculum.unsolved_start", "0",  # its start solves 0 of 2 validation episodes: pinned without a curriculum
    ],
    "reacher": [
        "--env", "Reacher-v5", "--epg.population", "6", "--generations", "3", "--eval_episodes", "2", "--test_episodes", "2",
        "--workers", "0", "--seed", "1",
    ],
}
# fmt: on
WEIGHTS = ("pretrained_model/model.safetensors", "checkpoint/value_net.safetensors")


def outcome(out: Path) -> dict:
    """What a run produced, as stored: every metrics row but its wall time, the test report, weight hashes,
    and who run.mcap says each logged episode was."""
    from epg_lerobot.runlog import read_run_log

    rows = [{k: v for k, v in json.loads(line).items() if k != "wall_time"} for line in (out / "metrics.jsonl").read_text().splitlines()]
    hashes = {name: hashlib.sha256((out / name).read_bytes()).hexdigest() for name in WEIGHTS}
    logged = [[e.info[k] for k in ("generation", "kind", "individual", "seed", "return")] for e in read_run_log(out / "run.mcap").episodes]
    return {"rows": rows, "test": json.loads((out / "test.json").read_text()), "sha256": hashes, "logged": logged}


def run(name: str, out: Path) -> dict:
    from epg_lerobot.cli.adapt import main as adapt

    assert adapt([*RUNS[name], "--output_dir", str(out)]) == 0
    return outcome(out)


@pytest.mark.parametrize("name", list(RUNS))
def test_a_golden_run_gives_its_stored_rows_and_weights(name, tmp_path):
    stored = json.loads((GOLDEN / f"{name}.json").read_text())
    got = run(name, tmp_path / name)
    assert got["rows"] == stored["rows"]
    assert got["test"] == stored["test"]
    assert got["sha256"] == stored["sha256"]
    assert got["logged"] == stored["logged"]


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="oneDNN's ISA cap is x86's")
def test_the_package_caps_onednn_at_avx2_unless_the_user_chose():
    """The golden runs were stored on AVX2 machines; AVX-512 kernels gave the door run another sigma at 1e-6."""
    probe = [sys.executable, "-c", "import os, epg_lerobot; print(os.environ['ONEDNN_MAX_CPU_ISA'])"]
    env = {k: v for k, v in os.environ.items() if k != "ONEDNN_MAX_CPU_ISA"}

    def cap(**chosen: str) -> str:
        return subprocess.run(probe, env={**env, **chosen}, capture_output=True, text=True).stdout.strip()

    assert cap() == "AVX2" and cap(ONEDNN_MAX_CPU_ISA="AVX512_CORE") == "AVX512_CORE"


if __name__ == "__main__":
    import tempfile

    GOLDEN.mkdir(exist_ok=True)
    for name in RUNS:
        with tempfile.TemporaryDirectory() as tmp:
            (GOLDEN / f"{name}.json").write_text(json.dumps(run(name, Path(tmp) / name), indent=1) + "\n")
        print(f"wrote {GOLDEN / name}.json", file=sys.stderr)
