"""The paper's Fig. 8 on our door, and the ablations: success against learning env steps, final test success.

    .venv/bin/python experiments/reproduce_door.py --variants epg ppo es bc --configs 0.05 --seeds 0 1 2 3 4 -- --workers 0
    .venv/bin/python experiments/reproduce_door.py --variants epg epg_no_ppo epg_distill epg_average --seeds 0 1 2 -- --workers 0
    .venv/bin/python experiments/reproduce_door.py --aggregate-only      # re-tabulate the runs already on disk

Each (variant, config, seed) is one `epg-adapt` run into outputs/reproduce_door/<variant>_<config>_seed<seed>/,
all at the same learning-step budget (validation and test steps are not counted). A finished run is not
redone. Writes outputs/reproduce_door/door_results.{png,md,json}: per variant, the final policy's success on
its 100 held-out test episodes (mean +- std over seeds, and pooled with a Wilson interval), the learning
steps at which each seed's validation success first reached 90%, the lowest validation success after that,
and the wall time.
"""

import argparse
import json
from pathlib import Path

import numpy as np

from epg_lerobot.evaluation import wilson_interval
from epg_lerobot.reports import add_reproduction_flags, first_reach, run_adapt, seed_runs, write_results

ROOT = Path(__file__).resolve().parents[1]
# the ablations were measured on the previous defaults (8 individuals, 4 episodes each, no racing); pinned so
# that they reproduce what docs/results/door.md reports
PREVIOUS = ["--epg.population", "8", "--epg.episodes_per_individual", "4", "--epg.race", "false"]
# racing one individual at a time came later: the racing variants before it raced the whole population together
RACE_ALL = ["--epg.race_group", "24"]
PAPER_CROSSOVER = [*PREVIOUS, "--epg.elites", "3", "--epg.check_children", "4"]
SAMPLED_PPO = [*PREVIOUS, "--epg.fitness_actions", "sample", "--epg.optimal_mutation", "true", "--epg.probe_episodes", "0"]
VARIANTS = {
    "epg": [],  # the shipped defaults
    "ppo": ["--algo", "ppo"],  # BC + PPO, the paper's "BC + DPPO" (--ppo.episodes: 48 episodes a generation)
    "es": ["--algo", "es", "--es.lr", "0.002", "--es.population", "8", "--es.episodes_per_individual", "4"],  # ~half sigma a step
    "bc": ["--algo", "bc"],
    "epg_group4": ["--epg.race_group", "4"],  # raced 4 at a time: room for parallel envs, more steps
    "epg_group24": RACE_ALL,  # the whole population raced together (the defaults before groups of 1)
    "epg_pop8": [*RACE_ALL, "--epg.population", "8", "--epg.episodes_per_individual", "4"],  # 8 individuals x 4 episodes, racing
    "epg_pop20": [*RACE_ALL, "--epg.population", "20"],  # 20 individuals x 2 episodes
    "epg_pop16": [*RACE_ALL, "--epg.population", "16"],  # 16 individuals x 2 episodes
    "epg_pop16_k4": [*RACE_ALL, "--epg.population", "16", "--epg.episodes_per_individual", "4"],  # 16 individuals x 4 episodes
    "epg_accept8": [*RACE_ALL, "--epg.population", "16", "--epg.accept_episodes", "8"],  # 16 x 2, an 8-episode acceptance test
    # the same, and the child needs 2 more successes than its parent
    "epg_accept8_margin1": [*RACE_ALL, "--epg.population", "16", "--epg.accept_episodes", "8", "--epg.accept_margin", "1"],
    "epg_pop8_norace": PREVIOUS,  # the previous defaults: every mutant runs every episode
    "epg_sampled_ppo": SAMPLED_PPO,  # fitness on sampled actions, PPO on the elite (paper 4.2), no probing
    "epg_sampled_ppo_no_accept": [*SAMPLED_PPO, "--epg.accept_episodes", "0"],
    "epg_distill": [*PAPER_CROSSOVER, "--epg.child", "distill"],  # Algorithm 2's crossover of 3 elites
    "epg_distill_lambda0": [*PAPER_CROSSOVER, "--epg.child", "distill", "--epg.lambda0", "0"],
    "epg_average": [*PAPER_CROSSOVER, "--epg.child", "average"],
    "epg_recombine": [*PREVIOUS, "--epg.child", "recombine"],  # ES's rank-weighted step on the mutants as the child
    "epg_no_parent": [*PREVIOUS, "--epg.keep_parent", "false"],
    "epg_no_common_seeds": [*PREVIOUS, "--epg.common_seeds", "false"],
    "epg_sigma5e-4": [*PREVIOUS, "--epg.action_distance", "0", "--epg.sigma0", "0.0005"],  # the first version's mutation
}
CONFIGS = {
    "0.02": ["--door-offset", "0.02"],
    "0.05": ["--door-offset", "0.05"],
    "0.1": ["--door-offset", "0.1"],
    "handle": ["--door-offset", "0.05", "--handle-offset=-0.03,0,0"],  # handle moved along the leaf, door shifted too
    "ajar": ["--door-offset", "0.05", "--door-angle", "-0.2"],  # a door that starts ajar
}


def run_dir(out: Path, variant: str, config: str, seed: int) -> Path:
    return out / f"{variant}_{config}_seed{seed}"


def launch(out: Path, variant: str, config: str, seed: int, env_steps: int, extra: list[str]) -> None:
    flags = [*CONFIGS[config], *VARIANTS[variant], "--log_mcap", "false"]
    run_adapt(run_dir(out, variant, config, seed), seed, env_steps, flags, extra, ROOT)


def test_results(runs: list[Path]) -> list[dict]:
    return [json.loads((run / "test.json").read_text()) for run in runs if (run / "test.json").exists()]


def aggregate(out: Path, variants, configs, seeds, env_steps: int) -> dict:
    grid = np.linspace(0, env_steps, 41)
    lines = [
        "| config | variant | seeds | start (val.) | final test (mean +- std) | pooled test [95% CI] | steps to 90% (val.) "
        "| lowest val. after 90% | wall time |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    report, panels = {}, {}
    for config in configs:
        panel = panels.setdefault(f"door {config}", {})
        for variant in variants:
            dirs = [d for seed in seeds if (d := run_dir(out, variant, config, seed)).joinpath("test.json").exists()]  # finished runs
            runs, tests = seed_runs(dirs), test_results(dirs)
            if not runs:
                continue
            panel[variant] = runs
            finals = np.array([t["success_rate"] for t in tests])
            successes, episodes = sum(t["successes"] for t in tests), sum(t["episodes"] for t in tests)
            low, high = wilson_interval(successes, episodes)
            reach = [first_reach(rows, "success_rate", 0.9) for rows in runs]
            lowest = [
                min(r["success_rate"] for r in rows if r["env_steps"] >= hit)
                for rows, hit in zip(runs, reach, strict=True)
                if hit is not None
            ]
            wall = float(np.mean([rows[-1]["wall_time"] for rows in runs]))
            start = float(np.mean([rows[0]["success_rate"] for rows in runs]))
            final = f"{finals.mean():.0%} +- {finals.std():.0%}" if len(finals) else "-"
            pooled = f"{successes}/{episodes} [{low:.0%}, {high:.0%}]" if episodes else "-"
            lines.append(
                f"| {config} | {variant} | {len(runs)} | {start:.0%} | {final} | {pooled} | {_reached(reach)} | "
                f"{(f'{min(lowest):.0%}' if lowest else '-')} | {wall:.0f} s |"
            )
            report[f"{variant}_{config}"] = {
                "start": [r[0]["success_rate"] for r in runs],
                "test": finals.tolist(),
                "test_pooled": [successes, episodes],
                "reach90": reach,
                "lowest_after_90": lowest,
                "wall_time_s": wall,
            }
    write_results(out, "door_results", lines, report, panels, grid, "success_rate", "validation success rate")
    return report


def _reached(values: list[int | None]) -> str:
    hit = [v for v in values if v is not None]
    return f"{np.mean(hit):.0f} ({len(hit)}/{len(values)} seeds, max {max(hit)})" if hit else f"not reached (0/{len(values)})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--variants", nargs="+", default=["epg", "ppo", "es", "bc"], choices=list(VARIANTS))
    parser.add_argument("--configs", nargs="+", default=["0.05"], choices=list(CONFIGS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    add_reproduction_flags(parser, ROOT / "outputs" / "reproduce_door", 20_000)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if not args.aggregate_only:
        for config in args.configs:
            for seed in args.seeds:
                for variant in args.variants:
                    launch(args.out, variant, config, seed, args.env_steps, args.extra)
    aggregate(args.out, args.variants, args.configs, args.seeds, args.env_steps)


if __name__ == "__main__":
    main()
