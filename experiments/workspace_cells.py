"""One policy for the whole workspace, cell by cell (issue #17): EPG adapts the current student to one cell of
the workspace at a time, outward from the demo's door, and DAgger distils every cell's teacher into the student.

    .venv/bin/python experiments/workspace_cells.py --seed 0 -- --workers 0

Why: over the whole workspace at once EPG's few episodes land anywhere and its 0/1 fitness says nothing
where the parent never succeeds (docs/results/workspace.md, "far row"), while one door at a time it adapts in a few thousand
steps, and it does so in the far row when it starts from a policy that opens the row before. So:

1. The cells of the 5 x 5 grid inside the workspace go in rings by their distance from the demo's door
   (ring 0: the two cells beside it; ring 1: the next ones; ring 2: the far row, column and corners).
2. Each cell of a ring: the student (BC at first) runs `--check-episodes` validation episodes with the door
   drawn from the cell's box. If it opens `--good` of them it is the cell's teacher as it is; else
   `epg-adapt --door-region <cell box>` (shipped defaults, `--cell-steps` learning steps) adapts the student
   there, and the adapted policy is the teacher if its last validation beats the student's check.
3. After each ring, `--rounds` DAgger rounds over every cell so far: the student drives `--episodes-per-cell`
   training episodes per cell, the cell's teacher labels every state, the student regresses its mean onto all
   labels so far (`epg_lerobot/dagger.py`, `--steps` steps per round).

Everything the student learns comes from the one demo (through BC) and from rollouts of its own and its
teachers: no expert label. The trainer knows which cell it put each training door in and picks the teacher by
it; the student sees the frame and the hand state only. The final student is judged by `epg-eval --grid 5` on
held-out test seeds (and at offset 0.05, against the policy adapted to that offset alone).
Writes outputs/workspace_cells/seed<seed>/{cells/,student_ring<k>/,cells.jsonl,grid.json,...}.
"""

import argparse
import json
import math
import time
from pathlib import Path

from common import BC, judge  # experiments/common.py: a script's folder is on its path
from tqdm import tqdm

from epg_lerobot.dagger import Labels, fixed_teacher, labelled_episode, new_student, policy_act, regress
from epg_lerobot.envs.door import DoorEnv
from epg_lerobot.envs.scenario import DoorScenario, parse_region
from epg_lerobot.evaluation import evaluate
from epg_lerobot.policies.loading import load_policy, save_policy
from epg_lerobot.reports import load_rows, run_adapt
from epg_lerobot.seeds import VALIDATION, Purpose, training_seed

ROOT = Path(__file__).resolve().parents[1]
GRID = 5


def cell_boxes(n: int = GRID) -> list[tuple[tuple[float, float, float], str]]:
    """(centre, region text) of each grid cell whose centre lies inside the workspace."""
    workspace = parse_region("workspace")
    (x0, y0, z0), (x1, y1, z1) = workspace.low, workspace.high
    dx, dy = (x1 - x0) / n, (y1 - y0) / n
    cells = []
    for centre in workspace.grid(n):
        if workspace.contains(centre):
            x, y, _ = centre
            cells.append((centre, f"{x - dx / 2:.4f}:{x + dx / 2:.4f},{y - dy / 2:.4f}:{y + dy / 2:.4f},{z0}:{z1}"))
    return cells


def ring_of(centre: tuple[float, float, float], n: int = GRID) -> int:
    """Distance from the demo's door (offset 0) in cells, the larger of x and y: 0 for the cells beside it."""
    workspace = parse_region("workspace")
    dx, dy = ((hi - lo) / n for lo, hi in zip(workspace.low[:2], workspace.high[:2], strict=True))
    return max(0, math.ceil(max(abs(centre[0]) / dx, abs(centre[1]) / dy) - 0.5))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--check-episodes", type=int, default=10, help="validation episodes of the student per cell")
    parser.add_argument("--good", type=int, default=8, help="of them, opened doors that make the student the cell's teacher")
    parser.add_argument("--cell-steps", type=int, default=8000, help="epg-adapt learning steps on a cell the student fails")
    parser.add_argument("--rounds", type=int, default=2, help="DAgger rounds after each ring")
    parser.add_argument("--episodes-per-cell", type=int, default=3, help="training episodes per cell per DAgger round")
    parser.add_argument("--steps", type=int, default=800, help="regression steps per DAgger round")
    parser.add_argument("--batch-size", type=int, default=128)
    parser.add_argument("--grid-episodes", type=int, default=20, help="held-out test episodes per grid cell")
    parser.add_argument("--last-ring", type=int, default=GRID, help="stop after this ring (default: all of them)")
    parser.add_argument("--out", type=Path, default=ROOT / "outputs" / "workspace_cells")
    parser.add_argument("extra", nargs="*", help="more epg-adapt flags for the cells' runs, after --")
    args = parser.parse_args()
    if min(args.check_episodes, args.cell_steps, args.rounds, args.episodes_per_cell, args.steps, args.batch_size) < 1:
        parser.error("every count must be >= 1")
    if not 0 <= args.good <= args.check_episodes:
        parser.error(f"--good must be in [0, --check-episodes = {args.check_episodes}], got {args.good}")
    run = args.out / f"seed{args.seed}"
    run.mkdir(parents=True, exist_ok=True)
    student, optimizer, generator = new_student(BC, args.seed)
    cells = cell_boxes()
    rings = sorted({ring_of(centre) for centre, _ in cells if ring_of(centre) <= args.last_ring})
    teachers, labels, rows, learning_steps, start = {}, Labels(), [], 0, time.perf_counter()
    env = DoorEnv(DoorScenario(door_region=cells[0][1]).validate())
    for ring in rings:
        student_dir = save_policy(run / f"student_ring{ring}", student, adapted_by="experiments/workspace_cells.py")
        ring_student = load_policy(student_dir)  # the student as this ring starts: teacher of the cells it already opens
        for index, (centre, box) in enumerate(cells):
            if ring_of(centre) != ring:
                continue
            scenario = DoorScenario(door_region=box).validate()
            check = evaluate(student, [scenario], args.check_episodes, workers=0, seed=args.seed, progress=False, split=VALIDATION)[0][0]
            row = {"ring": ring, "cell": index, "centre": centre, "box": box, "student_check": check.success_rate}
            teacher, row["teacher"] = ring_student, "student"
            if check.successes < args.good:
                target = run / "cells" / f"cell{index}"
                flags = ["--door-region", box, "--policy.path", str(student_dir), "--test_episodes", "0"]
                run_adapt(target, args.seed, args.cell_steps, flags, args.extra, ROOT, quiet=True)
                adapted = load_rows(target)
                row.update(epg_start=adapted[0]["success_rate"], epg_end=adapted[-1]["success_rate"], epg_steps=adapted[-1]["env_steps"])
                learning_steps += adapted[-1]["env_steps"]
                if adapted[-1]["success_rate"] > check.success_rate:
                    teacher, row["teacher"] = load_policy(target), "epg"
            teachers[index] = (scenario, fixed_teacher(policy_act(teacher)))
            rows.append({**row, "wall_time": time.perf_counter() - start})
            print(json.dumps(rows[-1]), flush=True)
        for r in range(args.rounds):
            successes = jobs = 0
            labelled_before = len(labels)
            for index, (scenario, teacher) in tqdm(teachers.items(), desc=f"ring {ring} DAgger round {r}", leave=False):
                env.next_scenario = scenario
                for e in range(args.episodes_per_cell):
                    seed = training_seed(args.seed, ring, Purpose.DAGGER, r, index, e)
                    obs, actions, success = labelled_episode(env, seed, policy_act(student), teacher)
                    labels.add(obs, actions)
                    successes, jobs = successes + success, jobs + 1
            learning_steps += len(labels) - labelled_before
            loss = regress(student, optimizer, labels, args.steps, args.batch_size, generator)
            rows.append(
                {"ring": ring, "dagger_round": r, "student_success": successes / jobs, "labelled_states": len(labels), "loss": loss,
                 "learning_steps": learning_steps, "wall_time": time.perf_counter() - start}
            )  # fmt: skip
            print(json.dumps(rows[-1]), flush=True)
    env.close()
    (run / "cells.jsonl").write_text("".join(json.dumps(row) + "\n" for row in rows))
    final = save_policy(run / "pretrained_model", student, adapted_by="experiments/workspace_cells.py (final student)")
    summary = judge(final, run, args.out, "cells_maps.png", "cells + DAgger", args.grid_episodes)
    print(f"seed {args.seed}: {summary}; {learning_steps} learning steps, {rows[-1]['wall_time']:.0f} s to the final student")


if __name__ == "__main__":
    main()
