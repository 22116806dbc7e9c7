"""EPG where the moved demo is not enough (issue #17): the workspace policy of `epg-adapt --algo moved_demo`,
adapted by EPG to a scene change that shifting the demo does not cover, over the whole workspace.

    .venv/bin/python experiments/reproduce_workspace.py --algo moved_demo --seeds 0 1 2   # the start policies first
    .venv/bin/python experiments/workspace_beyond_shift.py --seeds 0 1 2 --door-angle=-0.2 --env-steps 60000

The moved demo shifts the demo's hand path with the door. A door that starts ajar, or a handle moved along the
leaf, changes the path itself, so there the workspace policy opens some doors and misses others: partial
success, which EPG's 0/1 fitness can rank (from BC, most of the workspace was 0% and it could not).

Per seed S, each step skipped where its output exists:
1. the start policy, outputs/reproduce_workspace_moved_demo/moved_demo_seed<S>, on the 5 x 5 grid of the
   workspace in the scene -> <out>/seed<S>/grid_start.json;
2. one `epg-adapt --door-region workspace <scene> --policy.path <start> --env_steps N --seed S` (EPG's shipped
   defaults otherwise; an interrupted run resumes) -> <out>/seed<S>/epg;
3. the adapted policy on the same grid -> <out>/seed<S>/grid.json; with `-- --keep_best true` that is the
   best-validated policy, and the last one (the run's checkpoint) goes on the grid too -> grid_last.json;
4. the adapted policy with each cell's doors drawn uniformly over the cell, edges and corners included
   (`--grid_draw uniform`, the same episodes a cell) -> <out>/seed<S>/grid_uniform.json.
Writes <out>/maps.png (start and adapted side by side, each seed) and <out>/results.md.
"""

import argparse
import json
from pathlib import Path

from common import grid_columns, grid_eval  # experiments/common.py: a script's folder is on its path

from epg_lerobot.plots import save_grid_maps
from epg_lerobot.reports import load_rows, run_adapt

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--door-angle", type=float, default=0.0, help="hinge angle at reset in rad (-0.2: ajar)")
    parser.add_argument("--handle-offset", default="0,0,0", help="handle shift along the leaf (x) and up (z), 'dx,0,dz' m")
    parser.add_argument("--env-steps", type=int, default=60_000, help="EPG's learning budget per seed")
    parser.add_argument("--grid-episodes", type=int, default=20, help="held-out test episodes per grid cell")
    parser.add_argument("--start", default="outputs/reproduce_workspace_moved_demo/moved_demo_seed{seed}", help="each seed's start policy")
    parser.add_argument("--out", type=Path, default=None, help="default outputs/workspace_beyond_shift/<scene>")
    parser.add_argument("extra", nargs="*", help="more epg-adapt flags, after --")
    args = parser.parse_args()
    scene = [f"--door-angle={args.door_angle}", f"--handle-offset={args.handle_offset}"]
    args.out = args.out or ROOT / "outputs" / "workspace_beyond_shift" / f"angle{args.door_angle:g}_handle{args.handle_offset}"
    starts = {seed: ROOT / args.start.format(seed=seed) for seed in args.seeds}
    for seed, start in starts.items():  # every start checked before any run
        if not (start / "pretrained_model" / "model.safetensors").exists():
            parser.error(f"no start policy at {start}: run experiments/reproduce_workspace.py --algo moved_demo --seeds {seed} first")
    maps, table = [], []
    for seed, start in starts.items():
        run = args.out / f"seed{seed}"
        run.mkdir(parents=True, exist_ok=True)
        before = grid_eval(start, run / "grid_start.json", args.grid_episodes, *scene)
        flags = ["--door-region", "workspace", *scene, "--policy.path", str(start), "--test_episodes", "0"]
        run_adapt(run / "epg", seed, args.env_steps, flags, args.extra, ROOT)
        after = grid_eval(run / "epg", run / "grid.json", args.grid_episodes, *scene)
        uniform = grid_eval(run / "epg", run / "grid_uniform.json", args.grid_episodes, *scene, "--grid_draw", "uniform")
        grids, rows = [before, after], load_rows(run / "epg")
        kept = rows[-1]["generation"]
        keeps_best = json.loads((run / "epg" / "adapt_config.json").read_text())["keep_best"]
        if keeps_best:  # the returned policy validated best; the checkpoint holds the last one
            kept = json.loads((run / "epg" / "checkpoint" / "state.json").read_text())["best"]["generation"]
            grids.append(grid_eval(run / "epg" / "checkpoint", run / "grid_last.json", args.grid_episodes, *scene))
        cells = " | ".join(grid_columns(grid, ".1%") for grid in [*grids, uniform])
        table.append(f"| {seed} | {rows[-1]['env_steps']} | {rows[-1]['wall_time']:.0f} s | {kept} | {cells} |")
        maps += [(f"start (moved demo), seed {seed}", before), (f"EPG, seed {seed}", after)]
    last = " last: grid mean | lowest | cells >= 70% |" if keeps_best else ""
    lines = [
        f"scene: {' '.join(scene)}; 5 x 5 grid of the workspace, {args.grid_episodes} held-out test episodes per cell",
        "",
        "| seed | learning steps | wall time | returned generation | start: grid mean | lowest | cells >= 70% "
        f"| EPG: grid mean | lowest | cells >= 70% |{last} EPG, doors uniform over each cell: mean | lowest | cells >= 70% |",
        "| ---: " * (13 + 3 * bool(last)) + "|",
        *table,
    ]
    save_grid_maps(args.out / "maps.png", maps)
    (args.out / "results.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
