"""Wall time per EPG generation on 1 and 2 processes, measured side by side in one run.

    .venv/bin/python scripts/bench_distributed.py --generations 3

Runs `epg-adapt` (shipped defaults: door offset 0.05, population 8 x 2 episodes, 20 held-out eval
episodes per generation) three ways and times generations from metrics.jsonl, startup excluded:
one process stepping its envs in-process (--workers 0), one process with 2 env worker processes that run
the policy themselves (the default), and 2 ranks (--nproc 2 --workers 0). With the default race group, a
race round gives every env an episode: two individuals a round on 2 workers or 2 ranks. Writes
docs/distributed_bench.{json,md}.
"""

import argparse
import json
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
        sys.executable, "-m", "epg_lerobot.scripts.adapt", "--door-offset", "0.05", "--generations", str(generations),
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
    args = parser.parse_args()
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for i, (name, flags) in enumerate(SETUPS.items()):
            seconds, steps = seconds_per_generation(flags, args.generations, Path(tmp) / str(i))
            results[name] = {"seconds_per_generation": seconds, "env_steps": steps}
            print(f"{name}: {seconds:.1f} s/generation ({steps} env steps in {args.generations} generations)", flush=True)
    baseline = next(iter(results.values()))["seconds_per_generation"]
    lines = ["| setup | s / generation | speed-up over 1 process, --workers 0 |", "|---|---|---|"]
    for name, r in results.items():
        r["speedup"] = baseline / r["seconds_per_generation"]
        lines.append(f"| {name} | {r['seconds_per_generation']:.1f} | {r['speedup']:.2f}x |")
    table = "\n".join(lines)
    print(table)
    (ROOT / "docs" / "distributed_bench.json").write_text(json.dumps({"generations": args.generations, "results": results}, indent=2))
    (ROOT / "docs" / "distributed_bench.md").write_text(f"`{' '.join(['python', *sys.argv])}`\n\n{table}\n")


if __name__ == "__main__":
    main()
