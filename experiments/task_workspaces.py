"""Each Meta-World task's workspace, measured with its scripted expert (issue #31): where its object may stand.

    .venv/bin/python experiments/task_workspaces.py                      # all 49 tasks but the door (resumes)
    .venv/bin/python experiments/task_workspaces.py --tasks drawer-open-v3 --shard 0/2

Per task (the env a user gets: `TaskEnv`, physics only, +-1 cm jitter of object and hand):
1. the horizon: the expert at nominal on 20 seeds with Meta-World's 500 steps; 1.5 x its slowest success,
   rounded up to 50 steps, at least 100;
2. from nominal along +x, -x, +y, -y in 2.5 cm steps up to 15 cm, the last offset where the expert still solves
   >= 9 of 10 episodes (a scene the task's reset rejects counts as a failure);
3. the box those four make, shrunk one step at a time on the failing side until its four corners pass too.
Records go to experiments/task_workspaces/<task>.json (every offset tried, with its successes); then the
package's data file epg_lerobot/envs/task_workspaces.json (the box, horizon, camera, goal range and reward per task),
which validation reads. Seeds: 900000-900019 of the recording range, used by nothing else.
"""

import argparse
import json
import math
import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from common import DEFAULT_REWARD, REWARD_CHOICES  # noqa: E402  (experiments/common.py: a script's folder is on its path)
from tqdm import tqdm  # noqa: E402

from epg_lerobot.envs.scenario import DOOR_TASK  # noqa: E402
from epg_lerobot.envs.task_names import TASKS, check_task  # noqa: E402
from epg_lerobot.envs.task_scenario import WORKSPACES_FILE, goal_range  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "task_workspaces"
SEEDS = range(900_000, 900_020)
STEP, STEPS = 0.025, 6
EPISODES, NEEDED = 10, 9
CAMERA = "corner4"  # the door's, where experiments/task_cameras.py has not measured a better one
CAMERA_RECORDS = ROOT / "experiments" / "task_cameras"


class Judge:
    """The expert on one task's offsets, cached: an offset passes when >= NEEDED of EPISODES episodes succeed
    (it stops as soon as the answer is known)."""

    def __init__(self, task: str, horizon: int = 500) -> None:
        from epg_lerobot.envs.task_env import TaskEnv
        from epg_lerobot.envs.task_scenario import TaskScenario

        self.env = TaskEnv(TaskScenario(task, horizon=horizon), render=False)
        self.tried: dict[tuple[float, float], list[int]] = {}

    def episode(self, offset: tuple[float, float], seed: int) -> int | None:
        """Steps to success, or None."""
        from epg_lerobot.envs.metaworld_tasks import SceneRejected
        from epg_lerobot.envs.task_scenario import Offset

        self.env.next_scenario = self.env.scenario.at(Offset((offset[0], offset[1], 0.0)))
        try:
            self.env.reset(seed=seed)
        except SceneRejected:
            return None
        for step in range(self.env.scenario.horizon):
            _, _, success, truncated, _ = self.env.step(self.env.expert_action())
            if success:
                return step + 1
            if truncated:
                break
        return None

    def passes(self, offset: tuple[float, float]) -> bool:
        key = (round(offset[0], 4), round(offset[1], 4))
        if key not in self.tried:
            wins = fails = 0
            for seed in SEEDS[:EPISODES]:
                if self.episode(key, seed) is None:
                    fails += 1
                else:
                    wins += 1
                if wins >= NEEDED or fails > EPISODES - NEEDED:
                    break
            self.tried[key] = [wins, wins + fails]
        wins, _ = self.tried[key]
        return wins >= NEEDED


def horizon_of(task: str) -> tuple[int, int]:
    """(horizon, the expert's successes at nominal of len(SEEDS))."""
    judge = Judge(task)
    steps = [judge.episode((0.0, 0.0), seed) for seed in SEEDS]
    judge.env.close()
    done = [s for s in steps if s is not None]
    slowest = max(done) if done else 500
    return min(500, max(100, 50 * math.ceil(1.5 * slowest / 50))), len(done)


def measure(task: str) -> dict:
    start = time.perf_counter()
    horizon, nominal_successes = horizon_of(task)
    judge = Judge(task, horizon)
    extent = {}  # (axis, sign) -> steps
    for axis in (0, 1):
        for sign in (1, -1):
            k = 0
            while k < STEPS:
                offset = [0.0, 0.0]
                offset[axis] = sign * (k + 1) * STEP
                if not judge.passes(tuple(offset)):
                    break
                k += 1
            extent[axis, sign] = k
    while True:  # shrink the box until its corners pass
        failing = [
            (sx, sy)
            for sx in (1, -1)
            for sy in (1, -1)
            if extent[0, sx] and extent[1, sy] and not judge.passes((sx * extent[0, sx] * STEP, sy * extent[1, sy] * STEP))
        ]
        if not failing:
            break
        sx, sy = failing[0]
        axis, sign = (0, sx) if extent[0, sx] >= extent[1, sy] else (1, sy)
        extent[axis, sign] -= 1
    low, high, vector_nominal = judge.env._mw._random_reset_space.low, judge.env._mw._random_reset_space.high, judge.env._mw._nominal
    judge.env.close()
    return {
        "task": task,
        "horizon": horizon,
        "nominal_successes": nominal_successes,
        "nominal_episodes": len(SEEDS),
        "x": [round(-extent[0, -1] * STEP, 4), round(extent[0, 1] * STEP, 4)],
        "y": [round(-extent[1, -1] * STEP, 4), round(extent[1, 1] * STEP, 4)],
        "camera": CAMERA,  # the package file takes task_cameras.py's choice instead where it measured one
        "goal": goal_range(low, high, vector_nominal),
        "tried": [{"offset": list(k), "successes": v[0], "episodes": v[1]} for k, v in judge.tried.items()],
        "seconds": round(time.perf_counter() - start, 1),
    }


def chosen_camera(task: str) -> str:
    """experiments/task_cameras.py's choice for the task where it measured one, else the door's."""
    path = CAMERA_RECORDS / f"{task}.json"
    return json.loads(path.read_text())["chosen"] if path.exists() else CAMERA


def chosen_rewards() -> dict[str, str]:
    """experiments/task_table.py's reward choice per task (a task it has not chosen for: the default)."""
    choices = json.loads(REWARD_CHOICES.read_text()) if REWARD_CHOICES.exists() else {}
    return {task: choice["chosen"] for task, choice in choices.items()}


def write_package_file(tasks) -> None:
    records = {t: json.loads((OUT / f"{t}.json").read_text()) for t in tasks if (OUT / f"{t}.json").exists()}
    rewards = chosen_rewards()
    data = {
        t: {
            "x": r["x"],
            "y": r["y"],
            "horizon": r["horizon"],
            "camera": chosen_camera(t),
            "goal": r["goal"],
            "reward": rewards.get(t, DEFAULT_REWARD),
        }
        for t, r in sorted(records.items())
    }
    WORKSPACES_FILE.write_text(json.dumps(data, indent=1) + "\n")
    print(f"{len(data)} tasks -> {WORKSPACES_FILE}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="*", default=[t for t in TASKS if t != DOOR_TASK])
    parser.add_argument("--shard", default="0/1", help="i/n: every n-th task from the i-th (parallel processes)")
    parser.add_argument("--aggregate-only", action="store_true")
    args = parser.parse_args()
    tasks = [check_task(t) for t in args.tasks]
    index, count = (int(v) for v in args.shard.split("/"))
    OUT.mkdir(parents=True, exist_ok=True)
    if not args.aggregate_only:
        for task in tqdm(tasks[index::count], desc="tasks"):
            path = OUT / f"{task}.json"
            if not path.exists():
                record = measure(task)
                path.write_text(json.dumps(record, indent=1) + "\n")
                tqdm.write(f"{task}: x {record['x']} y {record['y']} horizon {record['horizon']} ({record['seconds']} s)")
    write_package_file([t for t in TASKS if t != DOOR_TASK])


if __name__ == "__main__":
    main()
