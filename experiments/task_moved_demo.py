"""Where `--algo moved_demo` applies (issue #31): does a task's one demo, moved with its object, still solve it?

    .venv/bin/python experiments/task_moved_demo.py                       # all 50 tasks (resumes)
    .venv/bin/python experiments/task_moved_demo.py --tasks pick-place-v3 --shard 0/2

Per task (physics only): the scripted expert's demo at nominal without jitter (seed 0, as `epg-record`
records it), then that demo moved with the object (`DemoFollower`, what `epg-record --moved_demo` and
`--algo moved_demo` use) on 4 jittered episodes in each cell centre of a 5 x 5 grid over the task's measured
workspace (test seeds; the door's grid skips the cells its workspace cuts off). It applies where the moved demo
solves >= 90% of those episodes: the object moves rigidly and nothing else (a goal) matters. Where the task has
a goal, the same with the goal moved by the same offset (the cells whose goal stays in Meta-World's goal range):
a pick-and-place demo carries the object to where the goal went. Records:
experiments/task_moved_demo/<task>.json; the summary: docs/results/task_moved_demo.md.
"""

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from epg_lerobot.envs.task_names import TASKS, check_task  # noqa: E402
from epg_lerobot.evaluation import wilson_interval  # noqa: E402
from epg_lerobot.seeds import TEST  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "task_moved_demo"
PAGE = ROOT / "docs" / "results" / "task_moved_demo.md"
GRID, PER_CELL, APPLIES = 5, 4, 0.9


def measure(task: str) -> dict:
    from epg_lerobot.datasets.moved_demo import DemoPath, demo_teacher
    from epg_lerobot.datasets.record import expert_teacher, record_demo_episode
    from epg_lerobot.envs.task_scenario import SceneFlags, TaskScenario
    from epg_lerobot.envs.vector import make_scenario_env, object_pos_of

    start = time.perf_counter()
    demo_scene = SceneFlags(task=task, jitter=0.0).plain().validate()
    env = make_scenario_env(demo_scene, render=False)
    frames = record_demo_episode(env, 0, expert_teacher)
    env.close()
    demo = DemoPath(
        np.stack([f["observation.state"][:3] for f in frames]).astype(np.float64),
        np.array([f["action"][3] for f in frames]),
        object_pos_of(demo_scene, 0),
    )
    scene = SceneFlags(task=task, object_region="workspace").plain()
    goal = isinstance(scene, TaskScenario) and scene.defaults.goal_low is not None
    record = {"task": task, "demo_success": bool(frames[-1]["next.success"][0])}
    for name, with_goal in (("object", False), ("object_and_goal", True))[: 2 if goal else 1]:
        cells = follow_over_grid(scene, demo_teacher(demo), with_goal)
        if not cells:  # no cell keeps the goal in its range
            record[name] = None
            continue
        successes, episodes = sum(c["successes"] for c in cells), sum(c["episodes"] for c in cells)
        record[name] = {
            "successes": successes,
            "episodes": episodes,
            "ci95": wilson_interval(successes, episodes),
            "lowest_cell": min(c["successes"] / c["episodes"] for c in cells),
            "applies": record["demo_success"] and successes >= APPLIES * episodes,
            "cells": cells,
        }
    record["seconds"] = round(time.perf_counter() - start, 1)
    return record


def follow_over_grid(scene, teacher, with_goal: bool) -> list[dict]:
    """The moved demo in each grid cell inside the workspace (with the goal moved alike: the cells whose goal
    stays in its range), PER_CELL jittered test episodes each."""
    import dataclasses

    from epg_lerobot.datasets.record import record_demo_episode
    from epg_lerobot.envs.scenario import Offset
    from epg_lerobot.envs.vector import make_scenario_env

    region = scene.region
    env = make_scenario_env(scene.at((0.0, 0.0, 0.0)), render=False)
    cells, seed = [], TEST.start
    for cell in region.grid(GRID):
        if not region.contains(cell):
            continue
        placed = scene.at(cell)
        if with_goal:
            defaults = scene.defaults
            if not all(lo <= v <= hi for lo, v, hi in zip(defaults.goal_low, cell, defaults.goal_high, strict=True)):
                continue
            placed = dataclasses.replace(placed, goal_offset=Offset(cell))
        env.next_scenario = placed
        wins = 0
        for _ in range(PER_CELL):
            wins += record_demo_episode(env, seed, teacher)[-1]["next.success"][0]
            seed += 1
        cells.append({"offset": list(cell), "successes": int(wins), "episodes": PER_CELL})
    env.close()
    return cells


def column(result: dict | None) -> str:
    if result is None:
        return "-"
    low, high = result["ci95"]
    verdict = "**applies**" if result["applies"] else "no"
    return f"{result['successes']}/{result['episodes']} [{low:.0%}, {high:.0%}], lowest cell {result['lowest_cell']:.0%}: {verdict}"


def aggregate() -> None:
    records = [json.loads(p.read_text()) for p in sorted(OUT.glob("*.json"))]
    applies = [r["task"] for r in records if r["object"]["applies"]]
    with_goal = [r["task"] for r in records if (r.get("object_and_goal") or {}).get("applies")]
    lines = [
        "# Where `--algo moved_demo` applies: the one demo moved with the task's object (issue #31)",
        "",
        f"Per task: the scripted expert's demo at nominal (seed 0, no jitter), moved with the object over a {GRID} x {GRID}",
        f"grid of the task's measured workspace ({PER_CELL} jittered test episodes per cell centre); where the task has a",
        "goal, also with the goal moved by the same offset. It applies where the moved demo solves >= "
        f"{APPLIES:.0%}: with the object alone on {len(applies)} of {len(records)} tasks, with object and goal together on "
        f"{len(with_goal)} more of the tasks with a goal. Regenerate: `.venv/bin/python experiments/task_moved_demo.py`.",
        "",
        "| task | demo solves | object moved | object and goal moved |",
        "| --- | --- | --- | --- |",
    ]
    for r in records:
        lines.append(
            f"| {r['task']} | {'yes' if r['demo_success'] else 'no'} | {column(r['object'])} | {column(r.get('object_and_goal'))} |"
        )
    PAGE.write_text("\n".join(lines) + "\n")
    print(f"{len(applies)} of {len(records)} tasks (+{len(with_goal)} with the goal moved too) -> {PAGE}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="*", default=list(TASKS))
    parser.add_argument("--shard", default="0/1", help="i/n: every n-th task from the i-th (parallel processes)")
    parser.add_argument("--aggregate-only", action="store_true")
    args = parser.parse_args()
    index, count = (int(v) for v in args.shard.split("/"))
    OUT.mkdir(parents=True, exist_ok=True)
    if not args.aggregate_only:
        for task in tqdm([check_task(t) for t in args.tasks][index::count], desc="tasks"):
            path = OUT / f"{task}.json"
            if not path.exists():
                record = measure(task)
                path.write_text(json.dumps(record, indent=1) + "\n")
                tqdm.write(f"{task}: applies {record['object']['applies']} ({record['seconds']} s)")
    aggregate()


if __name__ == "__main__":
    main()
