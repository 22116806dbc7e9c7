"""The paper's Fig. 8 on our door: EPG vs BC + PPO vs ES vs BC, success rate against learning env steps.

    .venv/bin/python scripts/reproduce_door.py --offsets 0.02 0.05 0.1 --seeds 0 1 2 --env-steps 50000
    .venv/bin/python scripts/reproduce_door.py --aggregate-only      # re-plot the runs already on disk

Each (algo, offset, seed) is one `epg-adapt` run into outputs/reproduce_door/<algo>_<offset>_seed<seed>/,
all at the same learning-step budget (evaluation steps are not counted). A finished run is not redone.
Writes outputs/reproduce_door/door_results.{png,md,json}: mean +- std over seeds of the held-out success
rate, the learning steps at which each seed first reached 50% and 90%, and the wall time.
"""

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np

from epg_lerobot.reports import first_reach, seed_runs, write_results

ROOT = Path(__file__).resolve().parents[1]
ALGOS = ("epg", "ppo", "es", "bc")


def run_dir(out: Path, algo: str, offset: float, seed: int) -> Path:
    return out / f"{algo}_{offset:g}_seed{seed}"


def launch(out: Path, algo: str, offset: float, seed: int, env_steps: int, extra: list[str]) -> None:
    target = run_dir(out, algo, offset, seed)
    if (target / "pretrained_model" / "model.safetensors").exists():
        return
    resume = ["--resume", "true"] if (target / "checkpoint" / "state.json").exists() else ["--overwrite", "true"]
    cmd = [
        str(Path(sys.executable).parent / "epg-adapt"), "--algo", algo, "--door-offset", f"{offset:g}", "--seed", str(seed),
        "--env_steps", str(env_steps), "--output_dir", str(target), "--log_mcap", "false", *resume, *extra,
    ]
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, cwd=ROOT)


def aggregate(out: Path, algos, offsets, seeds, env_steps: int) -> dict:
    grid = np.linspace(0, env_steps, 41)
    lines = ["| offset | algo | seeds | start | final (mean +- std) | steps to 50% | steps to 90% | wall time |", "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    report, panels = {}, {}
    for offset in offsets:
        panel = panels.setdefault(f"door offset {offset:g} m", {})
        for algo in algos:
            runs = seed_runs(run_dir(out, algo, offset, seed) for seed in seeds)
            if not runs:
                continue
            panel[algo] = runs
            finals = np.array([rows[-1]["success_rate"] for rows in runs])
            reach = {lvl: [first_reach(rows, "success_rate", lvl) for rows in runs] for lvl in (0.5, 0.9)}
            wall = float(np.mean([rows[-1]["wall_time"] for rows in runs]))
            start = float(np.mean([rows[0]["success_rate"] for rows in runs]))
            lines.append(f"| {offset:g} | {algo} | {len(runs)} | {start:.0%} | {finals.mean():.0%} +- {finals.std():.0%} | {_reached(reach[0.5])} | {_reached(reach[0.9])} | {wall:.0f} s |")
            report[f"{algo}_{offset:g}"] = {"start": [r[0]["success_rate"] for r in runs], "final": finals.tolist(), "reach50": reach[0.5], "reach90": reach[0.9], "wall_time_s": wall}
    write_results(out, "door_results", lines, report, panels, grid, "success_rate", "held-out success rate")
    return report


def _reached(values: list[int | None]) -> str:
    hit = [v for v in values if v is not None]
    return f"{np.mean(hit):.0f} ({len(hit)}/{len(values)} seeds)" if hit else f"not reached (0/{len(values)})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algos", nargs="+", default=list(ALGOS), choices=ALGOS)
    parser.add_argument("--offsets", nargs="+", type=float, default=[0.02, 0.05, 0.1])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--env-steps", type=int, default=50_000)
    parser.add_argument("--out", type=Path, default=ROOT / "outputs" / "reproduce_door")
    parser.add_argument("--aggregate-only", action="store_true")
    parser.add_argument("extra", nargs="*", help="more epg-adapt flags, after --")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if not args.aggregate_only:
        for offset in args.offsets:
            for seed in args.seeds:
                for algo in args.algos:
                    launch(args.out, algo, offset, seed, args.env_steps, args.extra)
    aggregate(args.out, args.algos, args.offsets, args.seeds, args.env_steps)


if __name__ == "__main__":
    main()
