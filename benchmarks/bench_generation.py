"""Where an EPG generation's wall time goes, against the time its env steps alone take, in one run.

    .venv/bin/python benchmarks/bench_generation.py --generations 6 -- --workers 0

Builds the run the way epg-adapt does (shipped defaults; flags after `--` are epg-adapt's), then for each
generation times: the whole generation; its rollouts (every `AdaptContext.rollout` call: env steps plus the
policy's per-step forward passes); and the validation of its child. "Env steps alone" is the generation's
learning steps at the env-only rate of one in-process env, measured first with random actions (physics +
pixels, no policy): the same yardstick whatever the flags, so with worker processes stepping in parallel
the ratio can fall below 1. Ratio = generation wall / env steps alone: issue #15 asks for <= 1.5. Writes
outputs/bench/generation.{json,md}.
"""

import argparse
import json
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")


from common import OUT, build_run, env_only_rate  # noqa: E402  (benchmarks/common.py: a script's folder is on its path)

from epg_lerobot.epg.generation import epg_generation  # noqa: E402
from epg_lerobot.learning.context import AdaptContext  # noqa: E402
from epg_lerobot.seeds import VALIDATION  # noqa: E402


class TimedRollouts:
    """Wraps `ctx.rollout` to add up the seconds spent in it."""

    def __init__(self, ctx: AdaptContext) -> None:
        self.rollout, self.seconds = ctx.rollout, 0.0
        ctx.rollout = self

    def __call__(self, *args, **kwargs):
        start = time.perf_counter()
        try:
            return self.rollout(*args, **kwargs)
        finally:
            self.seconds += time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--generations", type=int, default=6)
    parser.add_argument("--env-steps", type=int, default=2000, help="steps of the env-only measurement")
    parser.add_argument("flags", nargs="*", help="epg-adapt flags, after --")
    args = parser.parse_args()
    flags = args.flags
    run = build_run(["--door-offset", "0.05", *flags])
    cfg, task, loaded, envs, ctx = run.cfg, run.task, run.loaded, run.envs, run.ctx
    one_env = task.make_envs(0, 1)
    rate = env_only_rate(one_env, args.env_steps)
    one_env.close()
    timed = TimedRollouts(ctx)
    mu, rows = loaded.policy.get_flat_params(), []
    for g in range(args.generations):
        timed.seconds = 0.0
        start = time.perf_counter()
        result = epg_generation(ctx, cfg.epg, g, mu)
        wall = time.perf_counter() - start
        rollouts = timed.seconds
        start = time.perf_counter()
        ctx.policy.set_flat_params(result.child)
        evaluation, _ = task.evaluate(loaded, envs, cfg.eval_episodes, cfg.seed, ctx.ranks, VALIDATION, False)
        eval_wall = time.perf_counter() - start
        mu = result.child
        alone = result.learn_steps / rate
        rows.append(
            {
                "generation": g,
                "learn_steps": result.learn_steps,
                "wall_s": wall,
                "rollouts_s": rollouts,
                "env_steps_alone_s": alone,
                "ratio": wall / alone if alone else None,
                "eval_steps": evaluation["eval_steps"],
                "eval_wall_s": eval_wall,
                "eval_ratio": eval_wall / (evaluation["eval_steps"] / rate),
                "success_rate": evaluation["success_rate"],
            }
        )
        print(json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in rows[-1].items()}), flush=True)
    envs.close()
    steps = sum(r["learn_steps"] for r in rows)
    total = {k: sum(r[k] for r in rows) for k in ("wall_s", "rollouts_s", "env_steps_alone_s", "eval_wall_s", "eval_steps")}
    lines = [
        f"`bench_generation.py --generations {args.generations} -- {' '.join(flags)}`: env-only rate of one in-process "
        f"env {rate:.0f} steps/s; the run: {envs.num_envs} sub-env(s), {cfg.workers} worker(s), {os.cpu_count()} CPUs",
        "",
        "| generation | learning steps | wall s | in rollouts s | env steps alone s | wall / alone | validation: steps, wall s, / alone |",
        "| ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        *(
            f"| {r['generation']} | {r['learn_steps']} | {r['wall_s']:.1f} | {r['rollouts_s']:.1f} | {r['env_steps_alone_s']:.1f} | "
            f"{r['ratio']:.2f} | {r['eval_steps']}, {r['eval_wall_s']:.1f}, {r['eval_ratio']:.2f} |"
            for r in rows
        ),
        f"| all | {steps} | {total['wall_s']:.1f} | {total['rollouts_s']:.1f} | {total['env_steps_alone_s']:.1f} | "
        f"{total['wall_s'] / total['env_steps_alone_s']:.2f} | {total['eval_steps']}, {total['eval_wall_s']:.1f}, "
        f"{total['eval_wall_s'] / (total['eval_steps'] / rate):.2f} |",
    ]
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "generation.md").write_text("\n".join(lines) + "\n")
    (OUT / "generation.json").write_text(json.dumps({"env_only_steps_per_s": rate, "flags": flags, "rows": rows}, indent=2))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
