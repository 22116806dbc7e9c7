"""Issue #32's judge over the whole workspace, edges and corners included: each recipe's policies with their doors
drawn uniformly over each of the 5 x 5 cells, beside the cell centres, read from the records.

    # the records come from one epg-eval per policy and draw (20 held-out test episodes a cell), e.g.
    .venv/bin/epg-eval --policy.path outputs/adapt/moved_demo_door_workspace_seed0 --door-region workspace \
        --grid 5 --grid_draw uniform --episodes 20 --output_json experiments/workspace_uniform/moved_demo_seed0_grid5_uniform.json
    .venv/bin/python experiments/workspace_uniform.py   # -> the table (stdout) and docs/workspace_uniform_cells_map.png

Recipes: `epg-adapt --algo moved_demo` (experiments/workspace_uniform/), the LeRobot way (`epg-record --moved_demo` +
`epg-train`, experiments/workspace_moved_demo/bc_loss/A_mse/) and stock `lerobot-train` on the same datasets
(.../bc_loss/L_shift/; .../bc_loss/L_auto/ from before `--policy.shift_augment` moved the image shifts from epg-train's
loop into the policy); a policy whose record is missing is left out.
"""

import json
from pathlib import Path

from common import grid_results, pooled  # experiments/common.py: a script's folder is on its path

from epg_lerobot.plots import save_grid_maps

ROOT = Path(__file__).resolve().parents[1]
MAP = ROOT / "docs" / "workspace_uniform_cells_map.png"
BC_LOSS = ROOT / "experiments" / "workspace_moved_demo" / "bc_loss"
RUNNER = ROOT / "experiments" / "workspace_uniform"


def runner(seed: int) -> tuple[Path, Path]:
    return RUNNER / f"moved_demo_seed{seed}_grid5_uniform.json", RUNNER / f"moved_demo_seed{seed}_grid5_centre.json"


def trained_on_the_dataset(folder: str):
    """The reports workspace_moved_demo.py and its uniform epg-eval leave for one trainer (`folder`)."""
    return lambda seed: (BC_LOSS / folder / f"seed{seed}" / "uniform.json", BC_LOSS / folder / f"seed{seed}" / "grid.json")


# (recipe, its maps' title, seed -> (uniform report, centre-grid report))
RECIPES = [
    ("`epg-adapt --algo moved_demo`", "epg-adapt --algo moved_demo", runner),
    ("`epg-record --moved_demo` + `epg-train`", "moved demos + epg-train", trained_on_the_dataset("A_mse")),
    ("the same datasets + stock `lerobot-train`, before the policy shifted its images", "moved demos + lerobot-train, no shifts",
     trained_on_the_dataset("L_auto")),
    ("the same datasets + stock `lerobot-train`", "moved demos + lerobot-train", trained_on_the_dataset("L_shift")),
]  # fmt: skip
SEEDS = (0, 1, 2)


def figures(report: dict) -> tuple[int, int, float]:
    """(successes, episodes, the lowest cell's rate) over the cells inside the workspace."""
    cells = grid_results(report)
    return sum(c["successes"] for c in cells), sum(c["episodes"] for c in cells), min(c["success_rate"] for c in cells)


def main() -> None:
    lines = [
        "| recipe | seed | doors uniform over each cell [Wilson 95%] | lowest cell | cell centres | lowest cell |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    maps = []
    for recipe, title, paths in RECIPES:
        for seed in SEEDS:
            uniform_path, centre_path = paths(seed)
            if not uniform_path.exists():
                continue
            uniform = json.loads(uniform_path.read_text())
            lowest = figures(uniform)[2]
            centre = "-", "-"
            if centre_path.exists():
                ck, cn, clowest = figures(json.loads(centre_path.read_text()))
                centre = f"{ck}/{cn} = {ck / cn:.1%}", f"{clowest:.0%}"
            lines.append(f"| {recipe} | {seed} | {pooled([grid_results(uniform)])} | {lowest:.0%} | {centre[0]} | {centre[1]} |")
            maps.append((f"{title}, seed {seed}", uniform))
        maps += [None] * (-len(maps) % len(SEEDS))  # the next recipe starts a row of its own
    save_grid_maps(MAP, maps, columns=len(SEEDS))
    print("\n".join(lines))
    print(f"{sum(m is not None for m in maps)} policies; maps in {MAP.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
