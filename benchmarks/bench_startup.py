"""Start-up: seconds from the command to the run's first episodes (issue #33 asks for <= 5 s).

    .venv/bin/python benchmarks/bench_startup.py --repeats 3
    .venv/bin/python benchmarks/bench_startup.py --repeats 3 --checkout /tmp/before   # another commit, beside

Runs the main job (`epg-adapt --door-offset 0.05`, shipped defaults, a scratch output dir) as a fresh process
with `--workers 2` (the default) and `--workers 0`, alternating, and stops it once its progress bar is drawn:
epg-adapt draws the bar right before the first validation's episodes go to the envs, so the time to the bar
is the time to the first env step, imports, policy, demo and env workers included. `--checkout` runs another
checkout's code with this venv (its folder first on the path), so two commits are timed in one run. Writes
outputs/bench/startup.json.
"""

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import OUT  # benchmarks/common.py: a script's folder is on its path

ROOT = Path(__file__).resolve().parents[1]
BAR = b"epg door"  # the bar's description: epg-adapt's algorithm and task


def time_to_bar(checkout: Path, workers: int, timeout_s: float) -> float:
    """Seconds from starting the command to its progress bar; the process group is killed then."""
    with tempfile.TemporaryDirectory() as out:
        command = [sys.executable, "-m", "epg_lerobot.cli.adapt", "--door-offset", "0.05", "--workers", str(workers)]
        command += ["--output_dir", out]
        env = {**os.environ, "PYTHONPATH": str(checkout), "MUJOCO_GL": "egl", "HF_HUB_OFFLINE": "1"}
        start = time.perf_counter()
        process = subprocess.Popen(command, cwd=checkout, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
        seen = b""
        try:
            while BAR not in seen:
                chunk = process.stdout.read1(4096)
                if not chunk or time.perf_counter() - start > timeout_s:
                    raise RuntimeError(f"no progress bar from {' '.join(command)}:\n{seen.decode(errors='replace')[-2000:]}")
                seen += chunk
            return time.perf_counter() - start
        finally:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--checkout", type=Path, default=None, help="another checkout, timed beside this one")
    parser.add_argument("--timeout_s", type=float, default=120.0)
    args = parser.parse_args()
    checkouts = {"this": ROOT, **({"other": args.checkout.resolve()} if args.checkout else {})}
    seconds: dict[str, list[float]] = {f"{name} --workers {w}": [] for name in checkouts for w in (2, 0)}
    for _ in range(args.repeats):  # alternated, so a slow minute of the VM hits every row alike
        for name, checkout in checkouts.items():
            for workers in (2, 0):
                seconds[f"{name} --workers {workers}"].append(time_to_bar(checkout, workers, args.timeout_s))
    report = {"command": "epg-adapt --door-offset 0.05", "checkouts": {k: str(v) for k, v in checkouts.items()}, "seconds": seconds}
    for row, values in seconds.items():
        print(f"{row}: median {statistics.median(values):.2f} s  ({', '.join(f'{v:.2f}' for v in values)})")
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "startup.json").write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
