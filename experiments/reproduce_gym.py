"""The paper's state-space experiments (section 5.1, Figs. 3-4): EPG vs DPPO vs ES, no demonstrations.

    .venv/bin/python experiments/reproduce_gym.py --seeds 0 1 2 --env-steps 40000
    .venv/bin/python experiments/reproduce_gym.py --aggregate-only
    .venv/bin/python experiments/reproduce_gym.py --operators current --envs Swimmer-v5 --env-steps 1000000 \
        --out outputs/reproduce_gym_1m -- --envs 4     # today's EPG operators; flags after -- go to epg-adapt
    .venv/bin/python experiments/reproduce_gym.py --operators current --tuned --envs Swimmer-v5 --env-steps 1000000 \
        --out outputs/reproduce_gym_1m_tuned -- --envs 4   # each method with its tuned knob

Four dense envs (Reacher, Hopper, HalfCheetah, Swimmer) and the two sparse ones (forward threshold, random
initial orientation). Budgets are what this 2-core machine affords next to everything else: by default
20k learning steps per run, population 4 x 1 episode, sigma0 0.02 (a fresh MLP, not a BC net), 3 eval
episodes, in-process envs (the paper ran
millions of steps on a cluster). Writes outputs/reproduce_gym/gym_results.{png,md,json}.
"""

import argparse
import json
from pathlib import Path

import numpy as np
from common import launch, run_dir  # experiments/common.py: a script's folder is on its path

from epg_lerobot.reports import add_reproduction_flags, seed_runs, write_results

ROOT = Path(__file__).resolve().parents[1]
ENVS = ("Reacher-v5", "Hopper-v5", "HalfCheetah-v5", "Swimmer-v5", "epg_lerobot/SparseHalfCheetah-v5", "epg_lerobot/SparseSwimmer-v5")
ALGOS = ("epg", "ppo", "es")
# The first Gym table (docs/results/gym.md) was measured with the first version's EPG operators: pinned here until it is re-run
# fmt: off
FIRST_EPG = [
    "--epg.action_distance", "0", "--epg.keep_parent", "false", "--epg.common_seeds", "false",
    "--epg.accept_episodes", "0", "--epg.child", "distill",
]
# fmt: on


# Each method's main knob as experiments/tune_gym.py chose it (tuning seed 100, Swimmer-v5, 300k steps; docs/results/gym.md)
TUNED = {"epg": ["--epg.action_distance", "0.3"], "ppo": ["--ppo.lr", "3e-4"], "es": ["--es.lr", "0.001"]}


def test_reports(out: Path, algo: str, env: str, seeds) -> list[dict]:
    """The finished runs' test.json (the final policy on held-out test seeds), in seed order."""
    paths = [run_dir(out, algo, env, seed) / "test.json" for seed in seeds]
    return [json.loads(path.read_text()) for path in paths if path.exists()]


def aggregate(out: Path, algos, envs, seeds, env_steps: int) -> None:
    lines = [
        "| env | algo | seeds | start return | final return (mean +- std) | best return | wall time |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    tests = [
        "| env | algo | finished seeds | test return per seed | mean +- std | test success per seed (episodes past the threshold) |",
        "| --- | --- | ---: | --- | ---: | --- |",
    ]
    panels, report = {}, {}
    for env in envs:
        panel = panels.setdefault(env.split("/")[-1], {})
        for algo in algos:
            runs = seed_runs(run_dir(out, algo, env, seed) for seed in seeds)
            if not runs:
                continue
            panel[algo] = runs
            finals = np.array([rows[-1]["eval_return"] for rows in runs])
            best = np.array([max(r["eval_return"] for r in rows) for rows in runs])
            start = np.mean([rows[0]["eval_return"] for rows in runs])
            wall = np.mean([rows[-1]["wall_time"] for rows in runs])
            lines.append(
                f"| {env} | {algo} | {len(runs)} | {start:.1f} | {finals.mean():.1f} +- {finals.std():.1f} | {best.mean():.1f} "
                f"| {wall:.0f} s |"
            )
            report[f"{algo}_{env}"] = {"final": finals.tolist(), "best": best.tolist(), "wall_time_s": float(wall)}
            if done := test_reports(out, algo, env, seeds):
                returns = np.array([t["eval_return"] for t in done])
                tests.append(
                    f"| {env} | {algo} | {len(done)} | {', '.join(f'{r:.1f}' for r in returns)} | {returns.mean():.1f} +- "
                    f"{returns.std():.1f} | {', '.join(f'{t["success_rate"]:.0%}' for t in done)} |"
                )
                report[f"{algo}_{env}"].update(test_return=returns.tolist(), test_success=[t["success_rate"] for t in done])
    table = [*lines, "", "Final policies on held-out test episodes:", "", *tests]
    write_results(out, "gym_results", table, report, panels, np.linspace(0, env_steps, 21), "eval_return", "held-out mean return")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algos", nargs="+", default=list(ALGOS), choices=ALGOS)
    parser.add_argument("--envs", nargs="+", default=list(ENVS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    add_reproduction_flags(parser, ROOT / "outputs" / "reproduce_gym", 20_000)
    parser.add_argument("--operators", choices=("first", "current"), default="first", help="first: pinned FIRST_EPG (the first Gym table)")
    parser.add_argument("--tuned", action="store_true", help="each method with its knob from the tuning round (TUNED)")
    args = parser.parse_args()
    operators = [*(FIRST_EPG if args.operators == "first" else []), *args.extra]
    args.out.mkdir(parents=True, exist_ok=True)
    if not args.aggregate_only:
        for env in args.envs:
            for seed in args.seeds:
                for algo in args.algos:
                    launch(args.out, algo, env, seed, args.env_steps, [*operators, *(TUNED[algo] if args.tuned else [])])
    aggregate(args.out, args.algos, args.envs, args.seeds, args.env_steps)


if __name__ == "__main__":
    main()
