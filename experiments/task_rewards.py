"""epg-adapt's reward per task (issue #31), chosen by validation at the shift, not by the test.

    .venv/bin/python experiments/task_rewards.py    # the choice from the 50-task table's runs, then the package file

The progress reward (1 on success, else half the best progress reached) ranks a shifted object's near misses, which
success alone scores 0 alike; over the table's non-door eligible tasks it tested higher (docs/results/task_table_variants.md).
Per task other than the door, the runs of `experiments/task_table.py` at its shift under each reward (its rows and the
variants that change nothing but `--reward`) are compared by the best validation at the shift of each run (what
--keep_best reads; 20 episodes of the validation seeds): progress, unless success alone validated higher on average
over the same 3 or more seeds. The test episodes play no part. Choices go to experiments/task_rewards.json; then
experiments/task_workspaces.py --aggregate-only writes them into the package's task file, which epg-adapt reads.
"""

import json
from pathlib import Path

import numpy as np
from task_table import RECORDS, VARIANTS, row_reward, superseded  # experiments/: a script's folder is on its path

from epg_lerobot.envs.scenario import DOOR_TASK
from epg_lerobot.envs.task_names import TASKS

ROOT = Path(__file__).resolve().parents[1]
CHOICES = ROOT / "experiments" / "task_rewards.json"
DEFAULT, ALTERNATIVE = "progress", "sparse"
SEEDS_NEEDED = 3


def runs_by_reward() -> dict[str, dict[str, dict[int, float]]]:
    """task -> reward -> seed -> the run's best validation at the shift, over every run that changed only the reward."""
    runs: dict[str, dict[str, dict[int, float]]] = {}
    for path in sorted([*RECORDS.glob("*.json"), *VARIANTS.glob("*/*.json")]):
        record = json.loads(path.read_text())
        flags = record.get("adapt_flags", [])
        if superseded(record) or (flags and (len(flags) != 2 or flags[0] != "--reward")):
            continue
        by_seed = runs.setdefault(record["task"], {}).setdefault(row_reward(record), {})
        by_seed[record["seed"]] = record["epg_validation_best"] if record.get("epg_last_stage", 1.0) == 1.0 else 0.0
    return runs


def choose(by_reward: dict[str, dict[int, float]]) -> dict:
    """The default, unless the alternative validated higher on average over the seeds both have (3 or more)."""
    default, alternative = by_reward.get(DEFAULT, {}), by_reward.get(ALTERNATIVE, {})
    seeds = sorted(set(default) & set(alternative))
    means = {r: round(float(np.mean([by_reward[r][s] for s in seeds])), 6) if seeds else None for r in (DEFAULT, ALTERNATIVE)}
    better = len(seeds) >= SEEDS_NEEDED and means[ALTERNATIVE] > means[DEFAULT]
    return {"chosen": ALTERNATIVE if better else DEFAULT, "seeds": seeds, "mean_best_validation": means}


def main() -> None:
    runs = runs_by_reward()
    choices = {task: choose(runs.get(task, {})) for task in TASKS if task != DOOR_TASK}
    CHOICES.write_text(json.dumps(choices, indent=1) + "\n")
    for task, c in choices.items():
        if c["seeds"]:
            means = ", ".join(f"{r} {m:.0%}" for r, m in c["mean_best_validation"].items())
            print(f"{task}: {c['chosen']} (seeds {c['seeds']}: {means})")
    print(f"{sum(c['chosen'] != DEFAULT for c in choices.values())} of {len(choices)} tasks not {DEFAULT} -> {CHOICES}")


if __name__ == "__main__":
    main()
