"""What the training passes (value fit, PPO, elite classifier, distillation) cost and what they buy, in one run.

    .venv/bin/python benchmarks/bench_training.py --seeds 0 1 2 --episodes 40

The shipped defaults train no network (the child is the best elite, found by selection alone); these passes
run only in the paper's configuration: fitness on sampled actions, PPO on each elite (optimal mutation)
with the shared value baseline, and Algorithm 2's distilled child of 3 elites (reproduce_door.py's
`epg_sampled_ppo` and `epg_distill`, here together). For each seed one generation 0 is collected at the
shifted door from policies/door_bc, and its inputs to the optimal mutation and to the crossover are kept.
Each setting below then reruns one pass on those same inputs (the value net restored first), is timed
alone, and its output policy is validated on the same `--episodes` validation seeds as every other
setting (common random numbers; test seeds stay unused). A setting changes one knob from the defaults.

Success per second is the success the pass adds over its input (PPO: over the elite before PPO; the
crossover: over the best improved elite) divided by the pass's seconds. Writes
outputs/bench/training.{json,md}.
"""

import argparse
import dataclasses
import json
import time

import torch
from common import OUT, build_run  # benchmarks/common.py: a script's folder is on its path

from epg_lerobot.epg import generation as epg
from epg_lerobot.evaluation import wilson_interval
from epg_lerobot.seeds import VALIDATION

# the paper's configuration, where every training pass runs (reproduce_door.py: SAMPLED_PPO + PAPER_CROSSOVER)
# fmt: off
PAPER = [
    "--epg.population", "8", "--epg.episodes_per_individual", "4", "--epg.race", "false", "--epg.elites", "3",
    "--epg.fitness_actions", "sample", "--epg.optimal_mutation", "true", "--epg.probe_episodes", "0",
    "--epg.child", "distill",
]
# fmt: on
# (pass, knob, value): one knob away from the defaults each; "threads": torch's intra-op threads for the pass
# (the env workers idle meanwhile), its output compared bitwise with the default's
PPO_SETTINGS = [
    ("ppo", "default", None),
    ("ppo", "epochs", 1),
    ("ppo", "epochs", 8),
    ("ppo", "minibatch_size", 256),
    ("ppo", "value_epochs", 1),
    ("ppo", "value_epochs", 8),
    ("ppo", "threads", 2),
]  # fmt: skip
CROSSOVER_SETTINGS = [
    ("crossover", "default", None), ("crossover", "classifier_steps", 100), ("crossover", "classifier_steps", 1000),
    ("crossover", "distill_steps", 25), ("crossover", "distill_steps", 400),
    ("crossover", "threads", 2),
]  # fmt: skip


class Captured:
    """Wraps one operator of the generation module to keep the arguments of its last call."""

    def __init__(self, name: str) -> None:
        self.function, self.args = getattr(epg, name), None
        setattr(epg, name, self)

    def __call__(self, *args):
        self.args = args
        return self.function(*args)


def setting_name(knob: str, value) -> str:
    return "default" if value is None else f"{knob} {value}"


def with_knob(cfg: epg.EPGConfig, part: str, knob: str, value) -> epg.EPGConfig:
    """cfg with one field of its PPO (`ppo`, value fit included) or crossover config replaced."""
    if value is None or knob == "threads":
        return cfg
    section = cfg.ppo if part == "ppo" else cfg.crossover
    return dataclasses.replace(cfg, **{part: dataclasses.replace(section, **{knob: value})})


def validate(run, params: torch.Tensor, episodes: int, seed: int) -> int:
    """Successes of `params` (acting with the mean) on the first `episodes` validation seeds of run `seed`."""
    run.ctx.policy.set_flat_params(params)
    evaluation, _ = run.task.evaluate(run.loaded, run.envs, episodes, seed, run.ctx.ranks, VALIDATION, False)
    return evaluation["successes"]


def timed(ctx, knob: str, value, function, *args):
    """(function(*args), its seconds), inside `ctx.training()` on `value` threads where the knob is threads, else on one."""
    ctx.train_threads = value if knob == "threads" else 1
    start = time.perf_counter()
    with ctx.training():
        result = function(*args)
    return result, time.perf_counter() - start


def bench_seed(seed: int, flags: list[str], episodes: int, only: list[str]) -> list[dict]:
    run = build_run(["--door-offset", "0.05", *PAPER, *flags, "--seed", str(seed)])
    ppo_call, child_call = Captured("optimal_mutation"), Captured("make_child")
    try:
        epg.epg_generation(run.ctx, run.cfg.epg, 0, run.loaded.policy.get_flat_params())
    finally:
        epg.optimal_mutation, epg.make_child = ppo_call.function, child_call.function
    if ppo_call.args is None:
        raise SystemExit(f"seed {seed}: no elite's episodes differed, so PPO did not run; try another seed")
    ctx, _, generation, everything, thetas, elites, elite_data, returns = ppo_call.args
    value_state = {k: v.clone() for k, v in ctx.value_net.state_dict().items()}  # as the optimal mutation found it

    def ppo(cfg):
        ctx.value_net.load_state_dict(value_state)
        improved, info = epg.optimal_mutation(ctx, cfg, generation, everything, thetas, elites, elite_data, returns)
        return improved, improved[0], info

    _, _, _, improved, child_data, elite_returns = child_call.args  # the default PPO's elites

    def crossover(cfg):
        child, steps, info = epg.crossover(ctx, cfg, generation, improved, child_data, elite_returns)
        return child, child, {**info, "dagger_steps": steps}

    average = validate(run, epg.average_params(improved), episodes, seed)
    rows = sweep(run, seed, episodes, PPO_SETTINGS, only, ppo, validate(run, thetas[elites[0]], episodes, seed))
    children = sweep(run, seed, episodes, CROSSOVER_SETTINGS, only, crossover, validate(run, improved[0], episodes, seed))
    rows += [{**r, "average_successes": average} for r in children]
    run.envs.close()
    return rows


def sweep(run, seed: int, episodes: int, settings, only: list[str], apply, input_successes: int) -> list[dict]:
    """One row per setting: `apply(cfg)` -> (its output, the policy to validate, info), timed. An output
    bitwise equal to the default's (the first setting) shares its validation instead of rerunning it."""
    rows, default = [], None
    for part, knob, value in settings:
        name = setting_name(knob, value)
        if only and name != "default" and name not in only:
            continue
        (output, policy, info), seconds = timed(run.ctx, knob, value, apply, with_knob(run.cfg.epg, part, knob, value))
        same = default is not None and torch.equal(output, default[0])
        successes = default[1] if same else validate(run, policy, episodes, seed)
        default = default or (output, successes)
        rows.append(
            {
                "seed": seed,
                "pass": part,
                "setting": name,
                "seconds": seconds,
                "successes": successes,
                "input_successes": input_successes,
                "episodes": episodes,
                "equals_default": same or name == "default",
                "info": {k: v for k, v in info.items() if isinstance(v, int | float | list)},
            }
        )
    return rows


def table(rows: list[dict]) -> list[str]:
    lines = [
        "| pass | setting | seconds (mean over seeds) | success after, pooled [95% CI] | input's success | added success / s |",
        "| --- | --- | ---: | ---: | ---: | ---: |",
    ]
    for part, knob, value in PPO_SETTINGS + CROSSOVER_SETTINGS:
        name = setting_name(knob, value)
        mine = [r for r in rows if r["pass"] == part and r["setting"] == name]
        if not mine:
            continue
        n = sum(r["episodes"] for r in mine)
        after, before = sum(r["successes"] for r in mine), sum(r["input_successes"] for r in mine)
        seconds = sum(r["seconds"] for r in mine) / len(mine)
        low, high = wilson_interval(after, n)
        gain = (after - before) / n / seconds
        lines.append(f"| {part} | {name} | {seconds:.2f} | {after}/{n} [{low:.0%}, {high:.0%}] | {before}/{n} | {gain:+.3f} |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--episodes", type=int, default=40, help="validation episodes per setting and seed")
    parser.add_argument("--only", nargs="+", default=[], help='settings to run besides the defaults, e.g. "threads 2"')
    parser.add_argument("flags", nargs="*", help="more epg-adapt flags, after --")
    args = parser.parse_args()
    rows = []
    for seed in args.seeds:  # the tables so far are written after each seed
        rows += bench_seed(seed, args.flags, args.episodes, args.only)
        lines = [
            f"`bench_training.py --seeds {' '.join(map(str, args.seeds))} --episodes {args.episodes} -- {' '.join(args.flags)}`: "
            f"generation 0 at door offset 0.05, seeds {sorted({r['seed'] for r in rows})} done, passes on one torch thread "
            "unless the setting says otherwise",
            "",
            *table(rows),
        ]
        OUT.mkdir(parents=True, exist_ok=True)
        (OUT / "training.md").write_text("\n".join(lines) + "\n")
        (OUT / "training.json").write_text(json.dumps({"flags": args.flags, "rows": rows}, indent=2))
        print("\n" + "\n".join(lines), flush=True)


if __name__ == "__main__":
    main()
