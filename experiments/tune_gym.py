"""The fair tuning round of the state-space experiments (issue #16 item 2): each method gets the same budget,
three settings of its main knob on one tuning seed, chosen before any 3-seed run.

    .venv/bin/python experiments/tune_gym.py -- --envs 4
    .venv/bin/python experiments/tune_gym.py --aggregate-only

The knobs and values are fixed here, before the runs: EPG's mutation scale in action units, PPO's Adam step,
ES's step on the mean (its sigma fixed at `--es.sigma` 0.02). Runs use reproduce_gym's SMALL setting and
today's EPG operators on seed 100, which no reported 3-seed run uses (those are 0, 1, 2). A setting's score
is its mean held-out return over the last quarter of its evaluations (the final one alone is one noisy
draw); the best score per method is the setting the 3-seed runs use. Writes outputs/tune_gym/tuning.{png,md,json}.
"""

import argparse
from pathlib import Path

import numpy as np
from common import launch, run_dir  # experiments/common.py: a script's folder is on its path

from epg_lerobot.reports import add_reproduction_flags, seed_runs, write_results

ROOT = Path(__file__).resolve().parents[1]
KNOBS = {
    "epg": ("--epg.action_distance", ("0.05", "0.15", "0.3")),
    "ppo": ("--ppo.lr", ("0.0001", "0.0003", "0.001")),
    "es": ("--es.lr", ("0.001", "0.002", "0.005")),
}
TUNING_SEED = 100


def score(rows: list[dict]) -> float:
    """Mean held-out return over the last quarter of a run's evaluations."""
    tail = rows[-max(1, len(rows) // 4) :]
    return float(np.mean([r["eval_return"] for r in tail]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algos", nargs="+", default=list(KNOBS), choices=list(KNOBS))
    parser.add_argument("--env", default="Swimmer-v5")
    add_reproduction_flags(parser, ROOT / "outputs" / "tune_gym", 300_000)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    setting_dir = {(a, v): args.out / f"{a}_{flag.lstrip('-')}{v}" for a, (flag, values) in KNOBS.items() for v in values}
    if not args.aggregate_only:
        for algo in args.algos:
            flag, values = KNOBS[algo]
            for value in values:
                launch(setting_dir[algo, value], algo, args.env, TUNING_SEED, args.env_steps, [*args.extra, flag, value])
    lines = [
        f"{args.env}, seed {TUNING_SEED}, {args.env_steps} learning steps per run; score = mean held-out return over the last quarter",
        "",
        "| algo | knob | value | score | final return | best return | wall time | chosen |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | :---: |",
    ]
    report, panel = {}, {}
    for algo in args.algos:
        flag, values = KNOBS[algo]
        runs = {v: seed_runs([run_dir(setting_dir[algo, v], algo, args.env, TUNING_SEED)]) for v in values}
        scored = {v: found[0] for v, found in runs.items() if found}
        best = max(scored, key=lambda v: score(scored[v]), default=None)
        for value, rows in scored.items():
            lines.append(
                f"| {algo} | `{flag}` | {value} | {score(rows):.1f} | {rows[-1]['eval_return']:.1f} | "
                f"{max(r['eval_return'] for r in rows):.1f} | {rows[-1]['wall_time']:.0f} s | {'yes' if value == best else ''} |"
            )
            report[f"{algo}{flag}={value}"] = {"score": score(rows), "final": rows[-1]["eval_return"], "chosen": value == best}
            panel[f"{algo} {flag.split('.')[-1].lstrip('-')} {value}"] = [rows]
    grid = np.linspace(0, args.env_steps, 21)
    write_results(args.out, "tuning", lines, report, {args.env: panel}, grid, "eval_return", "held-out mean return")


if __name__ == "__main__":
    main()
