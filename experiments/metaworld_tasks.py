"""Every Meta-World v3 task at nominal (issue #31, the first columns of the 50-task table): each task built as
LeRobot builds it, its scripted expert on held-out test seeds, and its policy camera's 48x48 frame by the
one-draw-call renderer against MuJoCo's own.

    .venv/bin/python experiments/metaworld_tasks.py                       # all 50, 100 episodes each (resumes)
    .venv/bin/python experiments/metaworld_tasks.py --tasks drawer-open-v3 --episodes 10
    .venv/bin/python experiments/metaworld_tasks.py --aggregate-only      # the table and the picture sheet

Per task, into --out/<task>.json (a finished task is not redone): the expert's successes on `--episodes` test
seeds (10^7, 10^7 + 1, ...; nothing is ever trained on them) with a Wilson interval and its steps to success;
the reset frame of the first seed through the task's policy camera (corner4 unless its camera sweep chose
another) by both renderers, the fraction of pixels whose largest channel difference is within 60/255 and the
mean difference (measured again, alone, where a record's camera is no longer the task's). Then
--out/metaworld_tasks.{md,json} and docs/metaworld_tasks_frames.png (each task: ours, MuJoCo's).
"""

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from epg_lerobot.envs.task_names import MT10, TASKS, check_task  # noqa: E402
from epg_lerobot.envs.task_scenario import policy_camera  # noqa: E402
from epg_lerobot.evaluation import wilson_interval  # noqa: E402
from epg_lerobot.seeds import TEST  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHIFT = 0.05  # the object's shift in x and y (m), as the door's --door-offset 0.05


def reset_frames(task: str) -> tuple[np.ndarray, np.ndarray]:
    """The reset frame of the first test seed through the task's policy camera, by the one-draw-call renderer and
    by MuJoCo's."""
    from epg_lerobot.envs.metaworld_tasks import make_task_env, policy_frame_and_mujocos, reset_placed

    env = make_task_env(task)
    reset_placed(env, None, TEST.start)
    try:
        return policy_frame_and_mujocos(env, policy_camera(task))
    finally:
        env.close()


def frame_fields(task: str) -> dict:
    """How close the task's policy-camera frame is to MuJoCo's."""
    from epg_lerobot.envs.metaworld_tasks import frame_agreement

    fast, full = reset_frames(task)
    return {
        "camera": policy_camera(task),
        "frame_pixels_within_60": frame_agreement(fast, full),
        "frame_mean_difference": float(np.abs(fast.astype(int) - full.astype(int)).mean()),
    }


def measure_placed(task: str, episodes: int, shift: float) -> dict:
    """The expert at the nominal scene (the centre of the task's randomisation range, or set_task's scene where
    the task rejects the centre; +-1 cm jitter) and with the object moved by (shift, shift, 0), on the same test
    seeds. A scene the task's own reset rejects (object and goal too close) is counted apart, not run."""
    from epg_lerobot.envs.metaworld_tasks import SceneRejected, expert_episode, make_task_env, placed, randomization, scripted_policy

    env, policy = make_task_env(task), scripted_policy(task)
    low, high = randomization(env)
    seeds = [TEST.start + k for k in range(episodes)]
    record = {"shift": shift, "placed_episodes": episodes}
    for name, offset in (("nominal", (0.0, 0.0, 0.0)), ("shifted", (shift, shift, 0.0))):
        runs, rejected = [], 0
        for seed in tqdm(seeds, desc=f"{task} {name}", leave=False):
            try:
                runs.append(expert_episode(env, policy, seed, placed(env, offset, seed=seed)))
            except SceneRejected:
                rejected += 1
        successes = sum(r.success for r in runs)
        record[f"expert_{name}_successes"] = successes
        record[f"expert_{name}_run"] = len(runs)
        record[f"expert_{name}_rejected"] = rejected
        record[f"expert_{name}_ci95"] = wilson_interval(successes, len(runs))
    record["nominal_is_centre"] = bool((placed(env, jitter=0.0) == (low + high) / 2).all())
    env.close()
    return record


def measure(task: str, episodes: int) -> dict:
    from epg_lerobot.envs.metaworld_tasks import expert_episode, make_task_env, scripted_policy

    start = time.perf_counter()
    env, policy = make_task_env(task), scripted_policy(task)
    runs = [expert_episode(env, policy, TEST.start + k) for k in tqdm(range(episodes), desc=task, leave=False)]
    env.close()
    successes = sum(r.success for r in runs)
    record = {
        "task": task,
        "mt10": task in MT10,
        "expert_successes": successes,
        "episodes": episodes,
        "expert_success_rate": successes / episodes,
        "expert_ci95": wilson_interval(successes, episodes),
        "expert_steps_mean": float(np.mean([r.steps for r in runs if r.success])) if successes else None,
        "failed_seeds": [r.seed for r in runs if not r.success],
        **frame_fields(task),
        "seconds": time.perf_counter() - start,
    }
    return record


def save_sheet(path: Path, frames: dict[str, tuple[np.ndarray, np.ndarray]], columns: int = 5) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = -(-len(frames) // columns)
    figure, axes = plt.subplots(rows, 2 * columns, figsize=(2 * columns * 1.1, rows * 1.3))
    for ax in axes.flat:
        ax.axis("off")
    for k, (task, (fast, full)) in enumerate(frames.items()):
        row, col = divmod(k, columns)
        axes[row, 2 * col].imshow(fast)
        axes[row, 2 * col + 1].imshow(full)
        axes[row, 2 * col].set_title(f"{task.removesuffix('-v3')} ({policy_camera(task)})", fontsize=6, loc="left")
    title = "each task through its policy camera: the one-draw-call frame (left) and MuJoCo's (right), 48x48, reset of test seed 0"
    figure.suptitle(title, fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def placed_column(record: dict, name: str) -> str:
    if f"expert_{name}_successes" not in record:
        return "-"
    run, rejected = record[f"expert_{name}_run"], record[f"expert_{name}_rejected"]
    if not run:
        return f"rejected ({rejected})"
    low, high = record[f"expert_{name}_ci95"]
    note = f", {rejected} rejected" if rejected else ""
    return f"{record[f'expert_{name}_successes']}/{run} [{low:.0%}, {high:.0%}]{note}"


def aggregate(out: Path, tasks) -> None:
    records = [json.loads((out / f"{t}.json").read_text()) for t in tasks if (out / f"{t}.json").exists()]
    lines = [
        f"{len(records)} of {len(TASKS)} tasks; the scripted expert at nominal on held-out test seeds; "
        "the policy camera's frame: its pixels within 60/255 of MuJoCo's",
        "",
        "| task | MT10 | expert, seed-drawn scenes [95% CI] | steps to success | expert at nominal | expert, object +5 cm | "
        "camera | frame pixels within 60 | frame mean difference |",
        "| --- | :---: | ---: | ---: | ---: | ---: | --- | ---: | ---: |",
    ]
    for r in records:
        low, high = r["expert_ci95"]
        steps = f"{r['expert_steps_mean']:.0f}" if r["expert_steps_mean"] is not None else "-"
        at = {name: placed_column(r, name) for name in ("nominal", "shifted")}
        lines.append(
            f"| {r['task']} | {'x' if r['mt10'] else ''} | {r['expert_successes']}/{r['episodes']} [{low:.0%}, {high:.0%}] | {steps} | "
            f"{at['nominal']} | {at['shifted']} | {r['camera']} | {r['frame_pixels_within_60']:.1%} | {r['frame_mean_difference']:.1f} |"
        )
    solved = sum(r["expert_success_rate"] >= 0.9 for r in records)
    shifted = [r for r in records if "expert_shifted_successes" in r]
    solved_shifted = sum(r["expert_shifted_run"] > 0 and r["expert_shifted_successes"] >= 0.9 * r["expert_shifted_run"] for r in shifted)
    agreement = [r["frame_pixels_within_60"] for r in records]
    lines += [
        "",
        f"Expert >= 90% on {solved} of {len(records)} tasks on seed-drawn scenes, with the object moved 5 cm on "
        f"{solved_shifted} of {len(shifted)}; frame agreement {min(agreement):.1%} (lowest) to {max(agreement):.1%}, "
        f"median {np.median(agreement):.1%}.",
    ]
    (out / "metaworld_tasks.md").write_text("\n".join(lines) + "\n")
    (out / "metaworld_tasks.json").write_text(json.dumps(records, indent=2))
    print("\n".join(lines))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=list(TASKS))
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "metaworld_tasks")
    parser.add_argument("--sheet", type=Path, default=ROOT / "docs" / "metaworld_tasks_frames.png")
    parser.add_argument("--aggregate-only", action="store_true")
    args = parser.parse_args()
    tasks = [check_task(t) for t in args.tasks]
    args.out.mkdir(parents=True, exist_ok=True)
    if not args.aggregate_only:
        for task in tqdm(tasks, desc="tasks"):
            path = args.out / f"{task}.json"
            record = json.loads(path.read_text()) if path.exists() else measure(task, args.episodes)
            if "expert_shifted_run" not in record:  # measured after the first columns: added to finished records
                record.update(measure_placed(task, args.episodes, SHIFT))
            if record["camera"] != policy_camera(task):  # its camera sweep chose another since
                record.update(frame_fields(task))
            path.write_text(json.dumps(record, indent=2))
    if set(tasks) == set(TASKS):  # the sheet shows all of them (the frames are re-rendered: a reset each)
        save_sheet(args.sheet, {task: reset_frames(task) for task in tqdm(tasks, desc="frames")})
    aggregate(args.out, tasks)


if __name__ == "__main__":
    main()
