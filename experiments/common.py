"""What the experiments share: the workspace grid judged with epg-eval (run once, read back), the Gym
table's small setting and run folders, and where the 50-task table's reward choice per task is kept."""

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from epg_lerobot.evaluation import wilson_interval
from epg_lerobot.plots import save_grid_maps
from epg_lerobot.reports import run_adapt

ROOT = Path(__file__).resolve().parents[1]
BC = ROOT / "policies" / "door_bc"
EVAL = str(Path(sys.executable).parent / "epg-eval")
EXPERT = "expert"  # epg-eval's --policy.path for Meta-World's scripted expert
# epg-adapt's reward per task, as experiments/task_table.py chose it (task_workspaces.py writes it into the task file)
REWARD_CHOICES, DEFAULT_REWARD = ROOT / "experiments" / "task_rewards.json", "progress"
# fmt: off
SMALL = [
    "--epg.population", "4", "--epg.elites", "2", "--epg.episodes_per_individual", "1", "--eval_episodes", "3",
    "--workers", "0", "--epg.crossover.dagger_iterations", "1", "--epg.sigma0", "0.02", "--es.lr", "0.005",
    "--es.population", "4", "--es.episodes_per_individual", "1", "--ppo.episodes", "4",
    "--test_episodes", "10",
]
# fmt: on


def run_step(cli: str, out: Path, *args: str) -> float:
    """One CLI run unless it finished before (`out`.done exists); its wall time, kept in the marker so that a
    resumed table still reports what each step cost (0 for a marker without one)."""
    done = out.with_name(out.name + ".done")
    if done.exists():
        return float(done.read_text() or 0)
    cmd = [str(Path(sys.executable).parent / cli), *args]
    print("+", " ".join(cmd), flush=True)
    start = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    seconds = time.perf_counter() - start
    done.write_text(f"{seconds:.1f}")
    return seconds


def run_eval(policy: Path | str, out: Path, episodes: int, *where: str) -> dict:
    """An epg-eval report, run once (an existing report is read back)."""
    if not out.exists():
        cmd = [EVAL, "--policy.path", str(policy), *where, "--episodes", str(episodes), "--output_json", str(out)]
        print("+", " ".join(cmd), flush=True)
        subprocess.run(cmd, check=True, cwd=ROOT)
    return json.loads(out.read_text())


def grid_eval(policy: Path | str, out: Path, episodes: int, *scene: str) -> dict:
    """The 5 x 5 grid of the workspace, in the scene of `scene`'s flags (e.g. --door-angle=-0.2)."""
    return run_eval(policy, out, episodes, "--door-region", "workspace", "--grid", "5", *scene)


def offset_eval(policy: Path | str, out: Path, episodes: int) -> dict:
    return run_eval(policy, out, episodes, "--door-offset", "0.05")["results"][0]


def grid_results(grid: dict) -> list[dict]:
    """Each grid cell's result (successes, episodes, rate) of an epg-eval grid report, the cells inside the workspace only."""
    return [c["result"] for c in grid["grid"]["cells"] if c["result"] is not None]


def pooled(grids: list[list[dict]]) -> str:
    """All the cells' episodes of all the grids (grid_results of each) as one rate with its Wilson interval."""
    successes, episodes = sum(c["successes"] for g in grids for c in g), sum(c["episodes"] for g in grids for c in g)
    low, high = wilson_interval(successes, episodes)
    return f"{successes}/{episodes} = {successes / episodes:.1%} [{low:.1%}, {high:.1%}]"


def grid_rates(grid: dict) -> list[float]:
    """Success per grid cell of an epg-eval grid report, the cells inside the workspace only."""
    return [result["success_rate"] for result in grid_results(grid)]


def grid_figures(grid: dict, mean_format: str = ".0%") -> tuple[str, str, str]:
    """A grid report's mean, lowest cell and cells >= 70% (of the cells inside the workspace), formatted."""
    rates = grid_rates(grid)
    return f"{np.mean(rates):{mean_format}}", f"{min(rates):.0%}", f"{sum(r >= 0.7 for r in rates)}/{len(rates)}"


def grid_columns(grid: dict, mean_format: str = ".0%") -> str:
    """The figures as markdown table cells."""
    return " | ".join(grid_figures(grid, mean_format))


def grid_summary(grid: dict) -> str:
    mean, lowest, passing = grid_figures(grid)
    return f"grid mean {mean}, lowest cell {lowest}, cells >= 70%: {passing}"


def save_maps_beside_bc(out: Path, png: str, label: str, episodes: int) -> None:
    """BC's grid map beside that of every seed<N>/grid.json under `out` (each titled `label`, seed<N>)."""
    bc = grid_eval(BC, out / "grid_bc.json", episodes)
    runs = [p for p in sorted(out.glob("seed*")) if (p / "grid.json").exists()]
    save_grid_maps(out / png, [("BC", bc)] + [(f"{label}, {p.name}", json.loads((p / "grid.json").read_text())) for p in runs])


def judge(policy: Path, run: Path, out: Path, png: str, label: str, episodes: int) -> str:
    """`policy` on the grid (run/grid.json) and at offset 0.05 (run/offset0.05.json, 100 episodes), the maps of
    every run under `out` beside BC's (out/png); the summary line."""
    grid = grid_eval(policy, run / "grid.json", episodes)
    at_offset = offset_eval(policy, run / "offset0.05.json", 100)
    save_maps_beside_bc(out, png, label, episodes)
    return f"{grid_summary(grid)}; offset 0.05: {at_offset['success_rate']:.0%}"


def run_dir(out: Path, algo: str, env: str, seed: int) -> Path:
    return out / f"{algo}_{env.replace('/', '_')}_seed{seed}"


def launch(out: Path, algo: str, env: str, seed: int, env_steps: int, operators: list[str]) -> None:
    """One run: skipped when finished, resumed when interrupted (reports.run_adapt)."""
    run_adapt(run_dir(out, algo, env, seed), seed, env_steps, ["--env", env, "--algo", algo, *SMALL], operators, ROOT, quiet=True)
