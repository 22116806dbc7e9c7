"""One policy for the whole workspace from the one demo, moved with the door (issue #17): record the demo of
datasets/door_demo moved to each training episode's door into a new LeRobotDataset, clone it, and judge the
clone on the grid of the workspace.

    .venv/bin/python experiments/workspace_moved_demo.py --seed 0

Why: door and handle move rigidly with the door, so the demo's hand path shifted by the door's displacement
opens the door anywhere the hand reaches (`epg_lerobot/datasets/moved_demo.py`: 299/300 doors drawn from the
workspace). What the whole-workspace policy lacked was demonstrations where the demo's policy fails, not
exploration: EPG's 0/1 fitness found none there (docs/results/workspace.md, "Cell by cell").

Per seed S, each step skipped where its output exists:
1. `epg-record --moved_demo datasets/door_demo --door-region workspace --episodes 44 --augment 4 --seed 1000*S`:
   44 demos, each at the door its recording seed draws from the workspace, and 4 noisy-action copies of each
   (the paper's augmentation, as datasets/door_demo) -> outputs/workspace_moved_demo/seed<S>/dataset;
2. `epg-train` on it (its defaults, `--seed S`; with `--from-bc`, fine-tuning policies/door_bc instead of a
   fresh network) -> seed<S>/policy/pretrained_model; with `--trainer lerobot`, stock `lerobot-train
   --policy.type=epg_gaussian` with epg-train's steps, batch and seed -> seed<S>/policy/checkpoints/last/pretrained_model;
3. `epg-eval --grid 5` (20 held-out test episodes per cell) -> seed<S>/grid.json, and at offset 0.05 (100) ->
   seed<S>/offset0.05.json; BC's map beside every seed's in moved_demo_maps.png.
Env steps: the moved demos' own (their noisy copies reuse their frames); the policy never gets the door's position.
"""

import argparse
import json
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

from common import BC, judge  # experiments/common.py: a script's folder is on its path

from epg_lerobot.configs.train import TrainConfig

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
DEMOS, COPIES = 44, 4
TRAIN_STEPS, TRAIN_BATCH = TrainConfig.steps, TrainConfig.batch_size  # epg-train's defaults, also given to lerobot-train


def run(cmd: list[str]) -> float:
    """Run one CLI from the repository root; its wall time in s."""
    print("+", " ".join(cmd), flush=True)
    start = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=ROOT)
    return time.perf_counter() - start


def train_command(args: argparse.Namespace, dataset: Path, policy: Path) -> list[str]:
    """epg-train on the moved demos, or stock lerobot-train with epg-train's steps, batch and seed (a fresh
    network either way, unless --from-bc with epg-train)."""
    flags = shlex.split(args.train_flags)
    if args.trainer == "lerobot":
        shutil.rmtree(policy, ignore_errors=True)  # lerobot-train refuses an existing output dir; a partial one is ours
        return [
            str(BIN / "lerobot-train"), "--policy.type=epg_gaussian", "--dataset.repo_id=epg-lerobot/door_workspace",
            f"--dataset.root={dataset}", f"--output_dir={policy}", f"--seed={args.seed}", f"--steps={TRAIN_STEPS}",
            f"--batch_size={TRAIN_BATCH}", f"--save_freq={TRAIN_STEPS}", "--num_workers=0", "--wandb.enable=false", *flags,
        ]  # fmt: skip
    return [
        str(BIN / "epg-train"), "--dataset.root", str(dataset), "--dataset.repo_id", "epg-lerobot/door_workspace",
        "--output_dir", str(policy), "--seed", str(args.seed), "--overwrite", "true",
        *(["--policy.path", str(BC)] if args.from_bc else []), *flags,
    ]  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--grid-episodes", type=int, default=20, help="held-out test episodes per grid cell")
    parser.add_argument("--from-bc", action="store_true", help="fine-tune policies/door_bc instead of training a fresh network")
    parser.add_argument("--out", type=Path, default=None, help="default outputs/workspace_moved_demo[_from_bc]")
    parser.add_argument("--trainer", choices=("epg", "lerobot"), default="epg", help="epg-train, or stock lerobot-train with its steps")
    parser.add_argument("--train-flags", default="", help='one change to epg-train\'s defaults, e.g. "--policy.bc_loss mse"')
    parser.add_argument("--record-flags", default="", help='one change to epg-record\'s, e.g. "--region-strata 5"')
    parser.add_argument("--dataset", type=Path, default=None, help="the moved-demo dataset (default: under --out)")
    args = parser.parse_args()
    if args.from_bc and args.trainer == "lerobot":
        parser.error("--from-bc fine-tunes with epg-train; lerobot-train here trains a fresh network")
    args.out = args.out or ROOT / "outputs" / ("workspace_moved_demo_from_bc" if args.from_bc else "workspace_moved_demo")
    run_dir = args.out / f"seed{args.seed}"
    dataset, policy, timing = args.dataset or run_dir / "dataset", run_dir / "policy", run_dir / "timing.json"
    model = policy / "pretrained_model" if args.trainer == "epg" else policy / "checkpoints" / "last" / "pretrained_model"
    walls = json.loads(timing.read_text()) if timing.exists() else {}
    if not (dataset / "meta" / "info.json").exists():
        walls["record_s"] = run([
            str(BIN / "epg-record"), "--moved_demo", "datasets/door_demo", "--door-region", "workspace", "--episodes", str(DEMOS),
            "--augment", str(COPIES), "--seed", str(1000 * args.seed), "--root", str(dataset), "--repo_id", "epg-lerobot/door_workspace",
            *shlex.split(args.record_flags),
        ])  # fmt: skip
    if not (model / "model.safetensors").exists():
        walls["train_s"] = run(train_command(args, dataset, policy))
    frames = json.loads((dataset / "meta" / "info.json").read_text())["total_frames"]
    walls["env_steps"] = frames // (COPIES + 1)
    timing.write_text(json.dumps(walls, indent=2))
    summary = judge(model, run_dir, args.out, "moved_demo_maps.png", "moved demo + BC", args.grid_episodes)
    took = f"record {walls.get('record_s', 0):.0f} s + train {walls.get('train_s', 0):.0f} s"
    print(f"seed {args.seed}: {summary}; {walls['env_steps']} env steps of demos, {took}")


if __name__ == "__main__":
    main()
