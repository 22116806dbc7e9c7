"""How well can one 48x48 image policy open the door over the whole workspace at all (issue #17)? DAgger from
the BC policy with Meta-World's scripted expert as the teacher.

    .venv/bin/python scripts/workspace_ceiling.py --seed 0

The expert reads the true door pose and opens the door in every grid cell; the student is policies/door_bc's
network and sees only what it sees in epg-adapt (the corner4 frame and the hand state). Round 0 the expert
drives, later rounds the student drives (its mean action) and the expert labels every state it visits; after
each round the student takes `--steps` Adam steps regressing its mean action onto all labelled states so far
(`epg_lerobot/dagger.py`). Training episodes draw their doors uniformly from the workspace on training seeds; the
grid evaluation (`epg-eval --grid 5`) is on held-out test seeds.

This is not an answer to the issue (the expert's labels are far more than one demonstration): it is the
ceiling of the policy and camera the issue prescribes. Where the student fails with labels at every visited
state, no adaptation from one demo can be asked to succeed; where it succeeds, what is left is learning.
Writes outputs/workspace_ceiling/seed<seed>/{pretrained_model/,dagger.jsonl,grid.json}, and
outputs/workspace_ceiling/ceiling_maps.png (BC and the students side by side).
"""

import argparse
import json
import time
from pathlib import Path

from reproduce_workspace import BC, grid_eval, grid_summary, save_maps_beside_bc
from tqdm import tqdm

from epg_lerobot.dagger import Labels, labelled_episode, new_student, policy_act, regress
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
    parser.add_argument("--out", type=Path, default=ROOT / "outputs" / "workspace_ceiling")
    args = parser.parse_args()
    if min(args.rounds, args.episodes, args.steps, args.batch_size, args.grid_episodes) < 1:
        parser.error("--rounds, --episodes, --steps, --batch-size and --grid-episodes must be >= 1")
    run = args.out / f"seed{args.seed}"
    run.mkdir(parents=True, exist_ok=True)
    loaded, optimizer, generator = new_student(BC, args.seed)
    env = DoorEnv(DoorScenario(door_region="workspace").validate())
    act, labels, rows, start = policy_act(loaded), Labels(), [], time.perf_counter()
    for r in range(args.rounds):
        driver, successes = "expert" if r == 0 else "student", 0
        for i in tqdm(range(args.episodes), desc=f"round {r} ({driver} drives)", leave=False):
            obs, actions, success = labelled_episode(env, training_seed(args.seed, r, Purpose.DAGGER, i), None if r == 0 else act, None)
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
    save_policy(run / "pretrained_model", loaded, adapted_by="scripts/workspace_ceiling.py (DAgger, scripted-expert labels)")
    grid = grid_eval(run / "pretrained_model", run / "grid.json", args.grid_episodes)
    save_maps_beside_bc(args.out, "ceiling_maps.png", "DAgger student", args.grid_episodes)
    print(f"seed {args.seed}: {grid_summary(grid)}")


if __name__ == "__main__":
    main()
