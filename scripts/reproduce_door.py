"""The paper's Fig. 8 on our door: EPG vs BC + PPO vs ES vs BC, success rate against learning env steps.

    .venv/bin/python scripts/reproduce_door.py --offsets 0.02 0.05 0.1 --seeds 0 1 2 --env-steps 50000
    .venv/bin/python scripts/reproduce_door.py --aggregate-only      # re-plot the runs already on disk

Each (algo, offset, seed) is one `epg-adapt` run into outputs/reproduce_door/<algo>_<offset>_seed<seed>/,
all at the same learning-step budget (evaluation steps are not counted). A finished run is not redone.
Writes outputs/reproduce_door/door_results.{png,md,json}: mean +- std over seeds of the held-out success
rate, the learning steps at which each seed first reached 50% and 90%, and the wall time.
"""

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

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


def curve(rows: list[dict], grid: np.ndarray) -> np.ndarray:
    """Success on a common step grid: the last evaluation at or before each grid point."""
    steps = np.array([r["env_steps"] for r in rows])
    success = np.array([r["success_rate"] for r in rows])
    return np.array([success[np.searchsorted(steps, x, side="right") - 1] for x in grid])


def first_reach(rows: list[dict], level: float) -> int | None:
    return next((r["env_steps"] for r in rows if r["success_rate"] >= level), None)


def aggregate(out: Path, algos, offsets, seeds, env_steps: int) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = np.linspace(0, env_steps, 41)
    report, lines = {}, ["| offset | algo | seeds | start | final (mean +- std) | steps to 50% | steps to 90% | wall time |", "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    fig, axes = plt.subplots(1, len(offsets), figsize=(5 * len(offsets), 4), squeeze=False)
    for ax, offset in zip(axes[0], offsets):
        for algo in algos:
            runs = []
            for seed in seeds:
                path = run_dir(out, algo, offset, seed) / "metrics.jsonl"
                if path.exists():
                    runs.append([json.loads(line) for line in path.read_text().splitlines()])
            if not runs:
                continue
            curves = np.stack([curve(rows, grid) for rows in runs])
            mean, std = curves.mean(0), curves.std(0)
            ax.plot(grid, mean, label=algo)
            ax.fill_between(grid, mean - std, mean + std, alpha=0.2)
            finals = np.array([rows[-1]["success_rate"] for rows in runs])
            reach = {lvl: [first_reach(rows, lvl) for rows in runs] for lvl in (0.5, 0.9)}
            wall = np.mean([rows[-1]["wall_time"] for rows in runs])

            def fmt(values):
                hit = [v for v in values if v is not None]
                return f"{np.mean(hit):.0f} ({len(hit)}/{len(values)} seeds)" if hit else f"not reached (0/{len(values)})"

            start = np.mean([rows[0]["success_rate"] for rows in runs])
            lines.append(f"| {offset:g} | {algo} | {len(runs)} | {start:.0%} | {finals.mean():.0%} +- {finals.std():.0%} | {fmt(reach[0.5])} | {fmt(reach[0.9])} | {wall:.0f} s |")
            report[f"{algo}_{offset:g}"] = {"final": finals.tolist(), "start": [rows[0]["success_rate"] for rows in runs], "reach50": reach[0.5], "reach90": reach[0.9], "wall_time_s": wall}
        ax.set_title(f"door offset {offset:g} m")
        ax.set_xlabel("learning env steps")
        ax.set_ylabel("held-out success rate")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(out / "door_results.png", dpi=100)
    (out / "door_results.md").write_text("\n".join(lines) + "\n")
    (out / "door_results.json").write_text(json.dumps(report, indent=2))
    print("\n".join(lines))
    return report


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
