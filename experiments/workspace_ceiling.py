"""How well can one 48x48 image policy open the door over the whole workspace (issue #17)? DAgger from the BC
policy, with Meta-World's scripted expert as the teacher, or with the one demo moved with the door.

    .venv/bin/python experiments/workspace_ceiling.py --seed 0                  # the scripted expert teaches
    .venv/bin/python experiments/workspace_ceiling.py --seed 0 --teacher demo   # the recorded demo, shifted, teaches
    .venv/bin/python experiments/workspace_ceiling.py --seed 0 --teacher demo --teacher-drives --rounds 4   # BC on its episodes

The expert reads the true door pose and opens the door in every grid cell; the demo teacher follows the
dataset's demo path shifted by the episode's door position (`epg_lerobot.datasets.moved_demo`). The student is
policies/door_bc's network and sees only what it sees in epg-adapt (the corner4 frame and the hand state).
Round 0 the teacher drives, later rounds the student drives (its mean action; with --teacher-drives the teacher
again, which makes it behaviour cloning of the teacher's episodes) and the teacher labels every state; after
each round the student takes `--steps` Adam steps regressing its mean action onto all labelled states so far
(`epg_lerobot/dagger.py`). Training episodes draw their doors uniformly from the workspace on training seeds; the
grid evaluation (`epg-eval --grid 5`) is on held-out test seeds.

With the expert this is not an answer to the issue (its labels are far more than one demonstration): it is
the ceiling of the policy and camera the issue prescribes. With the demo teacher everything comes from the
one demo, and the trainer's knowledge of where it put each training door.
Writes outputs/workspace_ceiling[_demo]/seed<seed>/{pretrained_model/,dagger.jsonl,grid.json}, and
ceiling_maps.png beside them (BC and the students side by side).
"""

import argparse
import json
import time
from pathlib import Path

from common import BC, grid_eval, grid_summary, save_maps_beside_bc  # experiments/common.py: a script's folder is on its path
from tqdm import tqdm

from epg_lerobot.dagger import Labels, labelled_episode, new_student, policy_act, regress
from epg_lerobot.datasets.moved_demo import demo_teacher, load_demo_path
from epg_lerobot.datasets.record import expert_teacher
from epg_lerobot.envs.door import DoorEnv
from epg_lerobot.envs.scenario import DoorScenario
from epg_lerobot.policies.loading import save_policy
from epg_lerobot.seeds import Purpose, training_seed

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rounds", type=int, default=6, help="DAgger rounds (round 0: the expert drives)")
    parser.add_argument("--episodes", type=int, default=44, help="training episodes per round")
    parser.add_argument("--steps", type=int, default=1000, help="BC steps after each round")
    parser.add_argument("--batch-size", type=int, default=128)
    parser.add_argument("--grid-episodes", type=int, default=20, help="held-out test episodes per grid cell")
    parser.add_argument(
        "--teacher", choices=["expert", "demo"], default="expert", help="who labels: the scripted expert or the shifted demo"
    )
    parser.add_argument("--teacher-drives", action="store_true", help="the teacher drives every round, not only round 0")
    parser.add_argument("--dataset", type=Path, default=ROOT / "datasets" / "door_demo", help="the demo of --teacher demo")
    parser.add_argument("--out", type=Path, default=None, help="default outputs/workspace_ceiling[_demo][_teacher_drives]")
    args = parser.parse_args()
    name = "workspace_ceiling" + ("_demo" if args.teacher == "demo" else "") + ("_teacher_drives" if args.teacher_drives else "")
    args.out = args.out or ROOT / "outputs" / name
    if min(args.rounds, args.episodes, args.steps, args.batch_size, args.grid_episodes) < 1:
        parser.error("--rounds, --episodes, --steps, --batch-size and --grid-episodes must be >= 1")
    run = args.out / f"seed{args.seed}"
    run.mkdir(parents=True, exist_ok=True)
    loaded, optimizer, generator = new_student(BC, args.seed)
    env = DoorEnv(DoorScenario(door_region="workspace").validate())
    teacher = expert_teacher if args.teacher == "expert" else demo_teacher(load_demo_path(args.dataset))
    act, labels, rows, start = policy_act(loaded), Labels(), [], time.perf_counter()
    for r in range(args.rounds):
        driver, successes = args.teacher if r == 0 or args.teacher_drives else "student", 0
        for i in tqdm(range(args.episodes), desc=f"round {r} ({driver} drives)", leave=False):
            seed = training_seed(args.seed, r, Purpose.DAGGER, i)
            obs, actions, success = labelled_episode(env, seed, None if driver == args.teacher else act, teacher)
            labels.add(obs, actions)
            successes += success
        loss = regress(loaded, optimizer, labels, args.steps, args.batch_size, generator)
        rows.append(
            {"round": r, "driver": driver, "driver_success": successes / args.episodes, "labelled_states": len(labels), "loss": loss,
             "wall_time": time.perf_counter() - start}
        )  # fmt: skip
        print(json.dumps(rows[-1]), flush=True)
    env.close()
    (run / "dagger.jsonl").write_text("".join(json.dumps(row) + "\n" for row in rows))
    save_policy(run / "pretrained_model", loaded, adapted_by=f"experiments/workspace_ceiling.py (DAgger, {args.teacher} labels)")
    grid = grid_eval(run / "pretrained_model", run / "grid.json", args.grid_episodes)
    save_maps_beside_bc(args.out, "ceiling_maps.png", "DAgger student", args.grid_episodes)
    print(f"seed {args.seed}: {grid_summary(grid)}")


if __name__ == "__main__":
    main()
