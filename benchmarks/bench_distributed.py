"""Wall time per EPG generation on 1 and 2 processes, measured side by side in one run.

    .venv/bin/python benchmarks/bench_distributed.py --generations 3

Runs `epg-adapt` (shipped defaults: door offset 0.05, population 8 x 2 episodes, 20 held-out eval
episodes per generation) three ways and times generations from metrics.jsonl, startup excluded:
one process stepping its envs in-process (--workers 0), one process with 2 env worker processes that run
the policy themselves (the default), and 2 ranks (--nproc 2 --workers 0). With the default race group, a
race round gives every env an episode: two individuals a round on 2 workers or 2 ranks. Writes
docs/distributed_bench.{json,md}.
"""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).parents[1]
SETUPS = {
    name: flags.split()
    for name, flags in {
        "1 process, envs in-process (--workers 0)": "--workers 0",
        "1 process, 2 env workers (--workers 2)": "--workers 2",
        "2 processes (--nproc 2 --workers 0)": "--nproc 2 --workers 0",
    }.items()
}


def seconds_per_generation(flags: list[str], generations: int, out: Path) -> tuple[float, int]:
    # fmt: off
    command = [
        sys.executable, "-m", "epg_lerobot.cli.adapt", "--door-offset", "0.05", "--generations", str(generations),
        "--log_mcap", "false", "--output_dir", str(out), *flags,
    ]
    # fmt: on
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    steps = rows[-1]["env_steps"] + rows[-1]["eval_env_steps"] - rows[0]["eval_env_steps"]
    return (rows[-1]["wall_time"] - rows[0]["wall_time"]) / generations, steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=1, help="rounds of all setups, interleaved; the table shows medians")
    args = parser.parse_args()
    seconds: dict[str, list[float]] = {name: [] for name in SETUPS}
    steps: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for repeat in range(args.repeats):  # interleaved: a slow minute of this VM hits every setup alike
            for i, (name, flags) in enumerate(SETUPS.items()):
                wall, steps[name] = seconds_per_generation(flags, args.generations, Path(tmp) / f"{repeat}_{i}")
                seconds[name].append(wall)
                print(f"{name}: {wall:.1f} s/generation ({steps[name]} env steps in {args.generations} generations)", flush=True)
    medians = {name: statistics.median(s) for name, s in seconds.items()}
    baseline = next(iter(medians.values()))
    results = {
        name: {"seconds_per_generation": medians[name], "runs": s, "env_steps": steps[name], "speedup": baseline / medians[name]}
        for name, s in seconds.items()
    }
    lines = ["| setup | s / generation (median) | runs | speed-up over 1 process, --workers 0 |", "|---|---|---|---|"]
    for name, r in results.items():
        runs = ", ".join(f"{v:.1f}" for v in r["runs"])
        lines.append(f"| {name} | {r['seconds_per_generation']:.1f} | {runs} | {r['speedup']:.2f}x |")
    table = "\n".join(lines)
    print(table)
    report = {"generations": args.generations, "repeats": args.repeats, "results": results}
    (ROOT / "docs" / "distributed_bench.json").write_text(json.dumps(report, indent=2))
    (ROOT / "docs" / "distributed_bench.md").write_text(f"`{' '.join(['python', *sys.argv])}`\n\n{table}\n")


if __name__ == "__main__":
    main()
