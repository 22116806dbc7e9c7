"""Aggregating adaptation runs over seeds: curves on a common step grid, mean +- std, first-reach steps."""

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np


def adapt_command(target: Path, seed: int, env_steps: int, *flags: str) -> list[str]:
    """The `epg-adapt` command of one reproduction run into `target` (beside this interpreter)."""
    run = ["--seed", str(seed), "--env_steps", str(env_steps), "--output_dir", str(target)]
    return [str(Path(sys.executable).parent / "epg-adapt"), *run, *flags]  # flags after: they may override


def run_adapt(target: Path, seed: int, env_steps: int, flags: list[str], extra: list[str], cwd: Path, quiet: bool = False) -> None:
    """One reproduction run into `target`: skipped when finished, resumed when interrupted, else started afresh
    (`quiet`: only the command is printed, not the run's progress)."""
    if (target / "pretrained_model" / "model.safetensors").exists():
        return
    resume = ["--resume", "true"] if (target / "checkpoint" / "state.json").exists() else ["--overwrite", "true"]
    cmd = adapt_command(target, seed, env_steps, *flags, *resume, *extra)
    print("+", " ".join(cmd), flush=True)
    output = subprocess.DEVNULL if quiet else None
    subprocess.run(cmd, check=True, cwd=cwd, stdout=output, stderr=output)


def add_reproduction_flags(parser: argparse.ArgumentParser, out: Path, env_steps: int) -> None:
    """The flags every reproduction script shares: the budget, where runs go, re-tabulating only, and
    epg-adapt flags after --."""
    parser.add_argument("--env-steps", type=int, default=env_steps)
    parser.add_argument("--out", type=Path, default=out)
    parser.add_argument("--aggregate-only", action="store_true")
    parser.add_argument("extra", nargs="*", help="more epg-adapt flags, after --")


def load_rows(run: Path) -> list[dict] | None:
    path = run / "metrics.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else None


def seed_runs(run_dirs) -> list[list[dict]]:
    """The metrics rows of each finished-or-started run among `run_dirs` (one per seed); missing ones skipped."""
    return [rows for run in run_dirs if (rows := load_rows(run))]


def write_results(out: Path, stem: str, table: list[str], report: dict, panels: dict, grid: np.ndarray, key: str, ylabel: str) -> None:
    """out/<stem>.{png,md,json}: the mean +- std plot, the markdown table (also printed), the raw figures."""
    plot_panels(out / f"{stem}.png", panels, grid, key, ylabel)
    (out / f"{stem}.md").write_text("\n".join(table) + "\n")
    (out / f"{stem}.json").write_text(json.dumps(report, indent=2))
    print("\n".join(table))


def curve(rows: list[dict], grid: np.ndarray, key: str) -> np.ndarray:
    """`key` on a common step grid: the last evaluation at or before each grid point."""
    steps = np.array([r["env_steps"] for r in rows])
    values = np.array([r[key] for r in rows])
    return np.array([values[np.searchsorted(steps, x, side="right") - 1] for x in grid])


def first_reach(rows: list[dict], key: str, level: float) -> int | None:
    return next((r["env_steps"] for r in rows if r[key] >= level), None)


def plot_panels(path: Path, panels: dict[str, dict[str, list[list[dict]]]], grid: np.ndarray, key: str, ylabel: str) -> None:
    """One subplot per panel title, one mean +- std line per algorithm over its seeds' runs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(4.5 * len(panels), 3.6), squeeze=False)
    for ax, (title, algos) in zip(axes[0], panels.items(), strict=False):
        for algo, runs in algos.items():
            curves = np.stack([curve(rows, grid, key) for rows in runs])
            mean, std = curves.mean(0), curves.std(0)
            ax.plot(grid, mean, label=f"{algo} ({len(runs)} seeds)")
            ax.fill_between(grid, mean - std, mean + std, alpha=0.2)
        ax.set_title(title)
        ax.set_xlabel("learning env steps")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
