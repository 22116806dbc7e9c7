"""Doors where the parent failed recently (issue #32, `--epg.focus_failed`): goal-oriented exploration.

A parent that opens ~95% of a region's doors fails in one or two weak cells. The probe's doors and the
acceptance test's are drawn uniformly over the region, so they rarely land there: the probe often finds no
failure to rank mutants on, and a child that fixes the weak cell ties its parent on 4 fresh doors elsewhere.
With a focus, a share of those doors is drawn from the cells (the region's --region_strata grid, else 5 x 5)
that hold a door the parent failed on in its probes of the last FOCUS_MEMORY generations, read from the
metrics rows (so a resumed run focuses where the uninterrupted one did). The rest stay uniform, so a child
that breaks the other cells still loses. The policy sees what it always sees; only the training doors move.

`--epg.accept_strata` (`seeds_one_per_cell`) takes the acceptance test's doors one per cell instead, so the
test meets every cell, the weak one included, on the same doors for child and parent.
"""

import itertools
from dataclasses import dataclass

import numpy as np

from epg_lerobot.envs.scenario import OffsetRegion
from epg_lerobot.envs.task_scenario import Scenario
from epg_lerobot.seeds import Purpose, generator_seed, training_seed

FOCUS_MEMORY = 4  # generations whose failed probe doors the focus remembers
FOCUS_GRID = 5  # cells a side where the scenario has no --region_strata: the judge's grid
MAX_CANDIDATES = 10_000  # training seeds tried for one focused door before it stays an ordinary one
FAILED_KEY = "probe_failed_offsets"  # the metrics rows' field: where the parent failed in this generation's probe


@dataclass(frozen=True)
class Focus:
    """Where this generation's focused doors go: `share` of them into `cells` of `scenario`'s region."""

    scenario: Scenario  # the training scenario (a curriculum's stage), with a region
    cells: tuple[OffsetRegion, ...]  # the region's cells holding a recent failure
    share: float

    def holds(self, seed: int) -> bool:
        x, y = self.scenario.episode_offset(seed)[:2]
        return any(covers(cell, x, y) for cell in self.cells)


def covers(cell: OffsetRegion, x: float, y: float) -> bool:
    """Whether a cell's x-y box holds the offset (x, y), edges included."""
    return cell.low[0] <= x <= cell.high[0] and cell.low[1] <= y <= cell.high[1]


def failure_focus(scenario: Scenario, rows: list[dict], share: float) -> Focus:
    """The focus of the next generation: the cells of `scenario`'s region that hold a door the parent failed
    on in the last FOCUS_MEMORY generations' probes (failures outside the region, e.g. an earlier curriculum
    stage's, are left out)."""
    region = scenario.region
    failed = [p for row in rows[-FOCUS_MEMORY:] for p in row.get(FAILED_KEY, [])]
    cells = tuple(
        cell
        for cell in region.cells(scenario.region_strata or FOCUS_GRID)
        if cell.has_room() and any(covers(cell, x, y) for x, y in failed)
    )
    return Focus(scenario, cells, share)


def focused_seeds(seeds: list[int], run_seed: int, generation: int, purpose: int, focus: "Focus | None") -> list[int]:
    """`seeds` (one purpose's ordinary training seeds), each kept with probability 1 - share (a draw of its own
    stream) and otherwise replaced by the next seed of the focus stream whose door lies in a focused cell.
    Without a focus, or with no failure to focus on, `seeds` themselves."""
    if focus is None or not focus.cells or not focus.share:
        return seeds
    replaced = np.random.default_rng(generator_seed(run_seed, generation, Purpose.FOCUS, purpose)).random(len(seeds)) < focus.share
    candidates = (training_seed(run_seed, generation, Purpose.FOCUS, purpose, j) for j in itertools.count())

    def next_focused(ordinary: int) -> int:
        return next((s for s in itertools.islice(candidates, MAX_CANDIDATES) if focus.holds(s)), ordinary)

    return [next_focused(seed) if swap else seed for seed, swap in zip(seeds, replaced, strict=True)]


def importance_weights(seeds: list[int], focus: "Focus | None") -> list[float] | None:
    """Each seed's uniform door density over the density `focused_seeds` draws it from (`--epg.accept_weighted`):
    1 / ((1 - share) + share / P) inside the focused cells, whose share P of the region's area the uniform draw
    would put there, and 1 / (1 - share) outside. A weighted total is then an unbiased estimate of the total over
    doors uniform over the region, so a child that mends the weak cell but breaks a door elsewhere does not pass
    on the strength of the mended cell's extra doors. None: no focus this generation, every door plain."""
    if focus is None or not focus.cells or not focus.share:
        return None
    focused = sum(cell.area() for cell in focus.cells) / focus.scenario.region.area()
    inside, outside = 1 / ((1 - focus.share) + focus.share / focused), 1 / (1 - focus.share)
    return [inside if focus.holds(seed) else outside for seed in seeds]


def seeds_one_per_cell(scenario: Scenario, strata: int, run_seed: int, generation: int, purpose: int) -> list[int]:
    """One training seed per cell (with room) of `scenario`'s region cut `strata` x `strata`, in the cells' order:
    for each cell the first seed of the purpose's stream whose door lies in it. Deterministic in (run seed,
    generation, purpose); a cell no seed lands in within MAX_CANDIDATES draws a cell is left out."""
    cells = [cell for cell in scenario.region.cells(strata) if cell.has_room()]
    chosen: list[int | None] = [None] * len(cells)
    for j in range(MAX_CANDIDATES * len(cells)):
        seed = training_seed(run_seed, generation, purpose, j)
        x, y = scenario.episode_offset(seed)[:2]
        cell = next((i for i, c in enumerate(cells) if chosen[i] is None and covers(c, x, y)), None)
        if cell is not None:
            chosen[cell] = seed
            if all(s is not None for s in chosen):
                break
    return [s for s in chosen if s is not None]
