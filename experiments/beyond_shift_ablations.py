"""Issue #32's ablation table: every change tried for EPG beyond a shift (the door ajar 0.2 rad, the handle 8 cm
along the leaf), one row each, read from the records experiments/workspace_beyond_shift.py left.

    .venv/bin/python experiments/beyond_shift_ablations.py    # -> docs/results/beyond_shift_ablations.md

Per row, over its seeds: the grid's episodes pooled (22 cells x 20 held-out test episodes a seed) with a Wilson
interval, the seeds' grid means (mean +- standard deviation), each seed's lowest cell, how many seeds meet the
workspace bar (grid mean >= 90%, no cell below 70%), the learning steps, and what was decided. A record folder
not there yet is left out of the table.
"""

import json
from pathlib import Path

import numpy as np
from common import grid_results, pooled  # experiments/common.py: a script's folder is on its path

ROOT = Path(__file__).resolve().parents[1]
RECORDS = ROOT / "experiments" / "workspace_beyond_shift"
PAGE = ROOT / "docs" / "results" / "beyond_shift_ablations.md"
BAR_MEAN, BAR_CELL = 0.9, 0.7
UNIFORM = "grid_uniform.json"  # each cell's doors drawn uniformly over it (workspace_beyond_shift.py's step 4)
WORKSPACE_ANCHOR = "beyond-a-shift-epg-from-the-workspace-policy-the-door-ajar-everywhere"

# (scene, records folder, the grid file each seed's policy was judged by, the change, what was decided)
ABLATIONS = [
    ("ajar", "ajar", "grid.json", "shipped defaults, ~61k steps", "the baseline"),
    ("ajar", "ajar_accept8", "grid.json", "`--epg.accept_episodes 8`", "dropped: steadier across seeds, not higher"),
    ("ajar", "ajar_k4", "grid.json", "`--epg.episodes_per_individual 4`", "dropped: no better"),
    ("ajar", "ajar_120k_keep_best", "grid_last.json", "`--env_steps 120000` (the last policy)", "kept as the budget beyond a shift"),
    ("ajar", "ajar_120k_keep_best", "grid.json", "`--keep_best true` at 120k", "dropped: 20 validation episodes cannot see a weak cell"),
    ("ajar", "ajar_240k_keep_best", "grid_last.json", "`--env_steps 240000` (the last policy)", "dropped: a plateau, no higher than 120k"),
    ("ajar", "ajar_120k_tie", "grid.json", "`--epg.accept_margin=-0.5` at 120k (a tie accepts)", "dropped: the winner's curse returns"),
    (
        "ajar",
        "ajar_120k_focus50",
        "grid.json",
        "`--epg.focus_failed 0.5` at 120k (against the 120k last policy)",
        "dropped: seeds 0 and 2 fall (97.3 -> 90.9%, 99.8 -> 82.7%), seed 1 rises",
    ),
    (
        "ajar",
        "ajar_120k_focus50w",
        "grid.json",
        "`--epg.focus_failed 0.5 --epg.accept_weighted true` at 120k (the focus's acceptance importance-weighted; "
        "against the focus alone and the 120k last policy)",
        "dropped: every seed falls (72.0, 82.7, 72.5% against the focus's 90.9, 100, 82.7% and the baseline's 97.3, 90.0, 99.8%): "
        "weighted, the test rests on its ~2 uniform doors, a weaker check than 4, and 6-14 children got through",
    ),
    (
        "ajar",
        "ajar_120k_confirm16",
        "grid.json",
        "`--epg.accept_confirm 16` at 120k (a child that passes the 4-door test must also do as well as its parent on 16 "
        "more fresh doors; against the 120k last policy)",
        "dropped: seed 0 up (98.6 vs 97.3%, lowest cell 80 vs 70%), seeds 1 and 2 down (76.1 vs 90.0%, 94.3 vs 99.8%); "
        "6-7 of 8-10 children confirmed, the confirmation's 250-300 episodes cost 37-39 generations against 47-65",
    ),
    (
        "ajar",
        "ajar_120k_scene25",
        "grid.json",
        "`--curriculum.start 0.25 --curriculum.walks scene` (the angle walked out, 120k in all; against the 120k last policy)",
        "dropped for the ajar door: 1 of 3 at the bar against the baseline's 2 (98.6 vs 90.0% up; 91.4 vs 97.3%, 94.1 vs 99.8% down)",
    ),
    (
        "ajar",
        "ajar_120k_decay97",
        "grid.json",
        "`--epg.action_distance_decay 0.97` at 120k (mutations shrink 3% a generation, to ~0.03 by the end; against the 120k last policy)",
        "dropped: every seed falls (85.9 vs 97.3%, 79.1 vs 90.0%, 90.7 vs 99.8%)",
    ),
    (
        "ajar",
        "ajar_120k_accept8",
        "grid.json",
        "`--epg.accept_episodes 8` at 120k (against the 120k last policy)",
        "dropped: as at 61k, steadier, not higher: seeds 0 and 1 up (98.0 vs 97.3%, 91.1 vs 90.0%), seed 2 down (90.7 vs 99.8%)",
    ),
    (
        "ajar",
        "ajar_120k_probe48",
        "grid.json",
        "`--epg.probe_episodes 48` at 120k (the parent probes up to 48 doors for one it fails, not 16; against the 120k last policy)",
        "dropped: seed 0 level (97.3%), seeds 1 and 2 fall (77.7 vs 90.0%, 85.0 vs 99.8%)",
    ),
    (
        "ajar",
        "ajar_120k_keepbest_strata72",
        "grid.json",
        "`--keep_best true --eval_strata 5 --eval_episodes 72` at 120k (the walk's best on 72 validation doors, 3 a cell; "
        "against the 120k last policy)",
        "dropped: on every seed the best-validated policy is the last one, the same children bitwise: training falls short, not selection",
    ),
    (
        "ajar",
        "ajar_240k_keepbest_strata72",
        "grid.json",
        "the same at 240k (against the 240k last policy)",
        "dropped: the same children bitwise; seed 1's best is its last (89.3%, a 0% cell), seed 0's an earlier parent (97.3 vs 97.7%), "
        "seed 2's its last (99.8%): 2 of 3, as the last",
    ),
    ("handle", "handle_120k", "grid.json", "shipped defaults, `--env_steps 120000`", "the baseline"),
    ("handle", "handle_120k_cap16", "grid.json", "`--epg.accept_cap 16` at 120k (a tie plays on)", "dropped: seed 0 collapses (53%)"),
    (
        "handle",
        "handle_120k_focus50",
        "grid.json",
        "`--epg.focus_failed 0.5` at 120k (probe and acceptance doors)",
        "not adopted: seeds 0 and 2 up, seed 1 down (a 0% cell)",
    ),
    (
        "handle",
        "handle_120k_strata5",
        "grid.json",
        "`--region_strata 5` at 120k (every episode's door stratified over the 5 x 5 cells)",
        "dropped after 2 seeds: both below the baseline's (40.2 vs 88.2%, 89.8 vs 93.6%), seed 0 barely moved",
    ),
    (
        "handle",
        "handle_120k_scene25",
        "grid.json",
        "`--curriculum.start 0.25 --curriculum.walks scene` (the handle walked out, 120k in all)",
        "the first with seeds at the bar: 2 of 3 (99.5, 96.4% against 93.6, 90.7%; seed 0 85.0 against 88.2%); "
        "not a default: the ajar door falls with it",
    ),
    (
        "handle",
        "handle_120k_scene25_keepbest",
        "grid.json",
        "`--keep_best true` with the scene curriculum above (allowed now: the start validates at the target too), under "
        "today's `--curriculum.target_budget` default (120k steps at the target, 124-166k in all)",
        "not a default: 2 of 3 at the bar, as before; the walks are the records' above row for row to their ends; seed 0's "
        "best (generation 35) 90.9% against its last 85.0% (lowest cell 45 vs 20%), seeds 1 and 2 return their last, seed 2 "
        "one child better in the added steps (98.4 vs 96.4%)",
    ),
    (
        "handle",
        "handle_120k_acceptstrata5",
        "grid.json",
        "`--epg.accept_strata 5` at 120k (the acceptance doors one per 5 x 5 cell, 24 a test, the same for child and parent)",
        "dropped: seed 0 up (95.9 vs 88.2%), seeds 1 and 2 down (90.0 vs 93.6%, 84.8 vs 90.7%); "
        "17-21 generations in 120k against the baseline's 48-54",
    ),
    (
        "handle",
        "handle_120k_accept8",
        "grid.json",
        "`--epg.accept_episodes 8` at 120k",
        "not adopted: seed 1 at the bar (98.0 vs 93.6%, lowest cell 80%), seed 2 level (90.2 vs 90.7%), seed 0 stalls (38.4 vs 88.2%)",
    ),
    (
        "handle",
        "handle_120k_confirm16",
        "grid.json",
        "`--epg.accept_confirm 16` at 120k (16 more fresh doors for a child that passed the test)",
        "dropped: every seed falls (77.3 vs 88.2%, 73.2 vs 93.6%, 89.5 vs 90.7%); 31-38 generations in 120k against 48-54, "
        "validation stuck at 75-85% for the last quarter",
    ),
    (
        "handle",
        "handle_120k_keepbest_strata72",
        "grid.json",
        "`--keep_best true --eval_strata 5 --eval_episodes 72` at 120k (the walk's best on 72 validation doors, 3 a cell)",
        "not adopted: the same children bitwise; the walks' best beats their last on seeds 1 and 2 (95.5 vs 93.6%, lowest cell 45 vs 20%; "
        "92.5 vs 90.7%, 55 vs 15%), seed 0's best is its last (88.2%, a 0% cell): 0 of 3 at the bar",
    ),
]


def row(scene: str, folder: str, grid_file: str, change: str, decision: str) -> str | None:
    seeds = sorted(p for p in (RECORDS / folder).glob("seed*") if (p / grid_file).exists())
    if not seeds:
        return None
    grids = [grid_results(json.loads((p / grid_file).read_text())) for p in seeds]
    means = [np.mean([c["success_rate"] for c in g]) for g in grids]
    lowest = [min(c["success_rate"] for c in g) for g in grids]
    meets = sum(m >= BAR_MEAN and lo >= BAR_CELL for m, lo in zip(means, lowest, strict=True))
    steps = [json.loads((p / "metrics.jsonl").read_text().splitlines()[-1])["env_steps"] for p in seeds]
    uniform = [p / UNIFORM for p in seeds if grid_file == "grid.json" and (p / UNIFORM).exists()]
    drawn = "-"  # the uniform draw judges the returned policy, on every seed or not at all
    if uniform and len(uniform) == len(seeds):
        cells = [grid_results(json.loads(path.read_text())) for path in uniform]
        drawn = f"{pooled(cells)} (lowest cell {' / '.join(f'{min(c["success_rate"] for c in g):.0%}' for g in cells)})"
    return (
        f"| {scene} | {change} | {len(seeds)} | {pooled(grids)} "
        f"| {np.mean(means):.1%} +- {np.std(means):.1%} | {' / '.join(f'{v:.0%}' for v in lowest)} | {meets} of {len(seeds)} "
        f"| {drawn} | {min(steps) / 1000:.0f}-{max(steps) / 1000:.0f}k | {decision} | `{folder}` |"
    )


def parent_perfect(row: dict) -> bool:
    """Whether the parent succeeded on every fresh acceptance episode: its mean is 1, or with --epg.accept_weighted
    its weighted mean the weights' own (a weighted mean of successes is not a success count)."""
    weights = row.get("accept_weights")
    if weights is None:
        return row["accept_parent_fitness"] >= 1
    return abs(row["accept_parent_fitness"] * len(weights) - sum(weights)) < 1e-4


def selection_line(folder: str) -> list[str]:
    """What selection and acceptance did in the second half of each seed's run (from its metrics rows): a test the
    parent passed on every fresh episode is one the child cannot win (it must do strictly better)."""
    lines = []
    for path in sorted((RECORDS / folder).glob("seed*/metrics.jsonl")):
        k = json.loads((path.parent / "adapt_config.json").read_text())["epg"]["accept_episodes"]
        late = [json.loads(line) for line in path.read_text().splitlines()][1:]
        late = late[len(late) // 2 :]
        tested = [r for r in late if "child_accepted" in r]
        open_tests = [r for r in tested if not parent_perfect(r)]  # the parent failed a fresh episode
        played = sum(r["accept_child_episodes"] for r in open_tests)
        # a test's episodes a block: accept_episodes, or one per cell with --epg.accept_strata
        succeeded = round(sum(r["accept_child_fitness"] * r.get("accept_cells", k) * r.get("accept_blocks", 1) for r in open_tests))
        counted = "-" if any("accept_weights" in r for r in open_tests) else f"{succeeded}/{played}"  # weighted: no count
        lines.append(
            f"| `{folder}` | {path.parent.name[4:]} | {len(late)} | {sum(r.get('parent_kept', False) for r in late)} "
            f"| {len(tested)} | {len(tested) - len(open_tests)} | {sum(r['child_accepted'] for r in open_tests)} of {len(open_tests)} "
            f"| {counted} |"
        )
    return lines


def main() -> None:
    lines = [
        "# EPG beyond a shift: what was tried (issue #32)",
        "",
        "Written by `experiments/beyond_shift_ablations.py` from the records in `experiments/workspace_beyond_shift/`;",
        f"the runs, commands and maps are in [workspace](workspace.md#{WORKSPACE_ANCHOR}).",
        "Each row is one change to the row above it in its scene (or to the baseline), every seed started from that seed's",
        "`--algo moved_demo` workspace policy; judged on the 5 x 5 grid of the workspace, 20 held-out test episodes a cell.",
        f"The bar: grid mean >= {BAR_MEAN:.0%} and no cell below {BAR_CELL:.0%}, on every seed.",
        "",
        "| scene | change | seeds | grid episodes pooled [Wilson 95%] | grid mean over seeds | lowest cell per seed "
        "| seeds at the bar | doors uniform over each cell, pooled (lowest cell per seed) | learning steps | decided | records |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | --- |",
        *filter(None, (row(*ablation) for ablation in ABLATIONS)),
        "",
        "What selection and acceptance did in the second half of each run (`metrics.jsonl`): how often selection kept",
        "the parent; of the acceptance tests the selected child played, those its parent passed on every fresh",
        "episode (the child cannot beat that) and the others: how many the child won, and its successes over the",
        "episodes it played there (it stops once it cannot win, so this leans low). For `ajar_120k_tie` a tie accepts, so",
        "a perfect parent can be matched there.",
        "",
        "| records | seed | generations | parent kept by selection | acceptance tests | parent perfect | child accepted in the others "
        "| child's successes / episodes there |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        *[line for folder in dict.fromkeys(a[1] for a in ABLATIONS) for line in selection_line(folder)],
    ]
    PAGE.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
