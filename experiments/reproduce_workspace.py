"""One policy for the whole door workspace (issue #17): `epg-adapt --door-region workspace` from the BC policy,
judged on a grid of the workspace.

    .venv/bin/python experiments/reproduce_workspace.py --algo moved_demo --seeds 0 1 2   # BC on the demo moved to each door
    .venv/bin/python experiments/reproduce_workspace.py --seeds 0 1 2 --env-steps 60000 -- --workers 0   # EPG
    .venv/bin/python experiments/reproduce_workspace.py --aggregate-only

Per seed: one `epg-adapt --door-region workspace` run of `--algo` (EPG: `--curriculum.start 0.5`; moved_demo:
`--generations 4`) into outputs/reproduce_workspace[_moved_demo]/<algo>_seed<seed>/ (a finished run is not
redone, an interrupted one resumes); then `epg-eval --grid 5` over the workspace (25 cells,
22 inside x + y >= -0.10, `--episodes` held-out test episodes each) for BC once and for each adapted policy, and
each at the single offset 0.05 (the policy adapted to that offset alone is the `--single` run, e.g.
outputs/reproduce_door/epg_0.05_seed0). Writes outputs/reproduce_workspace/workspace_results.{md,json} and
workspace_maps.png (the scripted expert's map, the ceiling on the same episodes, and BC's beside each seed's).
"""

import argparse
import json
from pathlib import Path

from common import BC, EXPERT, grid_columns, grid_eval, offset_eval  # experiments/common.py: a script's folder is on its path

from epg_lerobot.plots import save_grid_maps
from epg_lerobot.reports import add_reproduction_flags, load_rows, run_adapt

ROOT = Path(__file__).resolve().parents[1]
DESIGNS = {
    # seed 0, 60k steps, validation on the whole workspace at the end: no curriculum 25%, a curriculum from half
    # the workspace 70% (docs/results/workspace.md); the other knobs stay the door's defaults
    "epg": ["--curriculum.start", "0.5"],
    # recipe C of docs/results/workspace.md: 4 rounds of 44 moved demos, 1,000 regression steps after each
    "moved_demo": ["--algo", "moved_demo", "--generations", "4"],
}
LABELS = {"epg": "EPG workspace", "moved_demo": "--algo moved_demo"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--algo", choices=sorted(DESIGNS), default="epg")
    add_reproduction_flags(parser, None, 60_000)
    parser.add_argument("--episodes", type=int, default=20, help="held-out test episodes per grid cell")
    parser.add_argument("--offset-episodes", type=int, default=100, help="held-out test episodes at the single offset 0.05")
    parser.add_argument("--single", default="outputs/reproduce_door/epg_0.05_seed{seed}", help="the single-offset run of each seed")
    args = parser.parse_args()
    args.out = args.out or ROOT / "outputs" / ("reproduce_workspace" + ("" if args.algo == "epg" else f"_{args.algo}"))
    args.out.mkdir(parents=True, exist_ok=True)
    runs = {seed: args.out / f"{args.algo}_seed{seed}" for seed in args.seeds}
    if not args.aggregate_only:
        for seed, target in runs.items():
            flags = ["--door-region", "workspace", *DESIGNS[args.algo], "--test_episodes", "0"]
            run_adapt(target, seed, args.env_steps, flags, args.extra, ROOT)
    expert = grid_eval(EXPERT, args.out / "grid_expert.json", args.episodes)
    expert_offset = offset_eval(EXPERT, args.out / "offset0.05_expert.json", args.offset_episodes)
    bc = grid_eval(BC, args.out / "grid_bc.json", args.episodes)
    bc_offset = offset_eval(BC, args.out / "offset0.05_bc.json", args.offset_episodes)
    lines = [
        f"5 x 5 grid of the workspace ({bc['grid']['cells_inside']} cells inside), {args.episodes} held-out test episodes per cell; "
        f"offset 0.05: {args.offset_episodes} episodes",
        "",
        "| policy | learning steps | wall time | grid mean | lowest cell | cells >= 70% | at offset 0.05 | single-offset policy at 0.05 |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        _line("scripted expert (true door pose: the ceiling)", None, expert, expert_offset, None),
        _line("BC (policies/door_bc)", None, bc, bc_offset, None),
    ]
    maps = [("scripted expert", expert), ("BC", bc)]
    report = {"expert": {"grid": expert["grid"], "offset": expert_offset}, "bc": {"grid": bc["grid"], "offset": bc_offset}}
    for seed, target in runs.items():
        if not (target / "pretrained_model" / "model.safetensors").exists():
            continue
        grid = grid_eval(target, args.out / f"grid_seed{seed}.json", args.episodes)
        at_offset = offset_eval(target, args.out / f"offset0.05_seed{seed}.json", args.offset_episodes)
        single_dir = ROOT / args.single.format(seed=seed)
        single = (
            offset_eval(single_dir, args.out / f"offset0.05_single_seed{seed}.json", args.offset_episodes)
            if (single_dir / "pretrained_model").exists()
            else None
        )
        lines.append(_line(f"{LABELS[args.algo]}, seed {seed}", load_rows(target), grid, at_offset, single))
        maps.append((f"{LABELS[args.algo]}, seed {seed}", grid))
        report[f"seed{seed}"] = {"grid": grid["grid"], "offset": at_offset, "single_offset": single, "rows": load_rows(target)}
    save_grid_maps(args.out / "workspace_maps.png", maps)
    (args.out / "workspace_results.md").write_text("\n".join(lines) + "\n")
    (args.out / "workspace_results.json").write_text(json.dumps(report, indent=2))
    print("\n".join(lines))


def _line(name: str, rows: list[dict] | None, grid: dict, offset: dict, single: dict | None) -> str:
    steps = f"{rows[-1]['env_steps']}" if rows else "-"
    wall = f"{rows[-1]['wall_time']:.0f} s" if rows else "-"
    at = f"{offset['success_rate']:.0%} [{offset['ci95'][0]:.0%}, {offset['ci95'][1]:.0%}]"
    versus = f"{single['success_rate']:.0%} [{single['ci95'][0]:.0%}, {single['ci95'][1]:.0%}]" if single else "-"
    return f"| {name} | {steps} | {wall} | {grid_columns(grid)} | {at} | {versus} |"


if __name__ == "__main__":
    main()
