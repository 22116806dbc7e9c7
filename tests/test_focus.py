"""--epg.focus_failed (issue #32): a share of the probe's and acceptance's doors where the parent failed lately."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from test_adapt import TINY

from epg_lerobot.envs.door import DoorEnv
from epg_lerobot.envs.scenario import DoorScenario
from epg_lerobot.learning.focus import (
    FAILED_KEY,
    FOCUS_MEMORY,
    covers,
    failure_focus,
    focused_seeds,
    importance_weights,
    seeds_one_per_cell,
)
from epg_lerobot.seeds import TRAINING, Purpose, training_seed

WORKSPACE = DoorScenario(door_region="workspace")
FAR_CORNER = (0.125, 0.098)  # inside the far corner cell of the workspace's 5 x 5 grid
NEAR_ROW = (0.025, -0.078)


def ordinary(count: int, generation: int = 3, purpose: int = Purpose.ROLLOUT) -> list[int]:
    return [training_seed(7, generation, purpose, k) for k in range(count)]


def rows_failing_at(*points) -> list[dict]:
    return [{"generation": 0, FAILED_KEY: [list(p) for p in points]}]


def test_the_focus_is_the_cells_that_hold_recent_failures():
    focus = failure_focus(WORKSPACE, rows_failing_at(FAR_CORNER, NEAR_ROW), 0.5)
    assert len(focus.cells) == 2
    region = WORKSPACE.region
    for cell in focus.cells:  # 5 x 5 cells of the region (a fifth of each side)
        assert cell.high[0] - cell.low[0] == pytest.approx((region.high[0] - region.low[0]) / 5)
    old = rows_failing_at(FAR_CORNER) + [{"generation": g} for g in range(1, FOCUS_MEMORY + 1)]
    assert failure_focus(WORKSPACE, old, 0.5).cells == ()  # more than FOCUS_MEMORY generations ago: forgotten
    assert failure_focus(WORKSPACE, rows_failing_at((0.5, 0.5)), 0.5).cells == ()  # outside the region
    strata = DoorScenario(door_region="workspace", region_strata=2)
    (quarter,) = failure_focus(strata, rows_failing_at(FAR_CORNER), 0.5).cells  # --region_strata's grid: 2 x 2
    assert quarter.high[0] - quarter.low[0] == pytest.approx((region.high[0] - region.low[0]) / 2)


def test_focused_seeds_move_their_share_into_the_failed_cells_deterministically():
    focus = failure_focus(WORKSPACE, rows_failing_at(FAR_CORNER), 0.5)
    plain = ordinary(400)
    seeds = focused_seeds(plain, 7, 3, Purpose.ROLLOUT, focus)
    assert seeds == focused_seeds(ordinary(400), 7, 3, Purpose.ROLLOUT, focus)  # the same on every call and machine
    moved = [i for i, (a, b) in enumerate(zip(plain, seeds, strict=True)) if a != b]
    assert 160 <= len(moved) <= 240  # half, by a draw of its own
    assert all(focus.holds(seeds[i]) and seeds[i] in TRAINING for i in moved)
    assert len(set(seeds)) == len(seeds)
    in_corner = sum(focus.holds(s) for s in seeds)
    assert in_corner >= len(moved) and sum(focus.holds(s) for s in plain) < 40  # ~1/24 of uniform doors land there
    accept = focused_seeds(ordinary(400, purpose=Purpose.ACCEPT), 7, 3, Purpose.ACCEPT, focus)
    assert not set(accept) & set(seeds)  # each purpose its own stream


def test_no_focus_or_nothing_failed_leaves_the_seeds_alone():
    plain = ordinary(50)
    assert focused_seeds(plain, 7, 3, Purpose.ROLLOUT, None) == plain
    assert focused_seeds(plain, 7, 3, Purpose.ROLLOUT, failure_focus(WORKSPACE, [], 0.5)) == plain
    assert focused_seeds(plain, 7, 3, Purpose.ROLLOUT, failure_focus(WORKSPACE, rows_failing_at(FAR_CORNER), 0.0)) == plain


def test_a_cells_area_is_its_share_of_the_uniform_draw_cut_included():
    region = WORKSPACE.region
    cells = region.cells(5)
    assert sum(c.area() for c in cells) == pytest.approx(region.area()) and region.area() < 0.25 * 0.22  # the x + y cut
    assert cells[0].area() == 0 and 0 < cells[1].area() < cells[-1].area() == pytest.approx(0.05 * 0.044)
    doors = [WORKSPACE.episode_offset(s)[:2] for s in ordinary(4000)]
    for cell in (cells[1], cells[5], cells[-1]):  # two the cut crosses, one it does not
        share = np.mean([covers(cell, x, y) for x, y in doors])
        assert share == pytest.approx(cell.area() / region.area(), abs=0.01)


def test_importance_weights_undo_the_focus_so_weighted_doors_count_as_uniform_ones():
    """E_q[p/q] = 1 and E_q[(p/q) 1_F] = P(F): over the focused draws themselves, not over the formula."""
    focus = failure_focus(WORKSPACE, rows_failing_at(FAR_CORNER, NEAR_ROW), 0.5)
    seeds = focused_seeds(ordinary(4000), 7, 3, Purpose.ACCEPT, focus)
    weights = np.array(importance_weights(seeds, focus))
    inside = np.array([focus.holds(s) for s in seeds])
    area_share = sum(c.area() for c in focus.cells) / WORKSPACE.region.area()
    assert 0.45 < inside.mean() < 0.6 and area_share < 0.1  # half the doors where a uniform draw puts under a tenth
    assert weights.mean() == pytest.approx(1.0, abs=0.06)
    assert (weights * inside).mean() == pytest.approx(area_share, rel=0.15)
    assert set(weights[~inside]) == {2.0} and weights[inside].max() < 0.2
    assert importance_weights(seeds, None) is None and importance_weights(seeds, failure_focus(WORKSPACE, [], 0.5)) is None


def test_acceptance_doors_one_per_cell_are_deterministic_and_fill_every_cell():
    """--epg.accept_strata: one training seed per 5 x 5 cell with room, its door inside that cell."""
    cells = [cell for cell in WORKSPACE.region.cells(5) if cell.has_room()]
    seeds = seeds_one_per_cell(WORKSPACE, 5, 7, 3, Purpose.ACCEPT)
    assert seeds == seeds_one_per_cell(WORKSPACE, 5, 7, 3, Purpose.ACCEPT) and len(seeds) == len(cells) < 25  # the x + y cut
    for seed, cell in zip(seeds, cells, strict=True):
        x, y = WORKSPACE.episode_offset(seed)[:2]
        assert covers(cell, x, y) and WORKSPACE.region.contains(tuple(WORKSPACE.episode_offset(seed))) and seed in TRAINING
    assert not set(seeds) & set(seeds_one_per_cell(WORKSPACE, 5, 7, 4, Purpose.ACCEPT))  # a new generation, new doors
    assert len(seeds_one_per_cell(WORKSPACE, 2, 7, 3, Purpose.ACCEPT)) == 4


def test_focus_flags_are_checked():
    from epg_lerobot.cli import parse_config
    from epg_lerobot.configs.adapt import AdaptConfig

    with pytest.raises(ValueError, match="needs --door-region"):
        parse_config(AdaptConfig, ["--door-offset", "0.05", "--epg.focus_failed", "0.5"]).validate()
    with pytest.raises(ValueError, match=r"in \[0, 1\]"):
        parse_config(AdaptConfig, ["--door-region", "workspace", "--epg.focus_failed", "1.5"]).validate()
    with pytest.raises(ValueError, match="drop --nproc"):
        parse_config(AdaptConfig, ["--door-region", "workspace", "--epg.focus_failed", "0.5", "--nproc", "2"]).validate()
    with pytest.raises(ValueError, match="accept_weighted weighs the focused acceptance doors"):
        parse_config(AdaptConfig, ["--door-region", "workspace", "--epg.accept_weighted", "true"]).validate()
    with pytest.raises(ValueError, match="accept_weighted weighs the focused acceptance doors"):
        parse_config(AdaptConfig, ["--door-region", "workspace", "--epg.focus_failed", "1", "--epg.accept_weighted", "true"]).validate()
    with pytest.raises(ValueError, match="drop --region_strata"):
        flags = ["--door-region", "workspace", "--region_strata", "5", "--epg.focus_failed", "0.5", "--epg.accept_weighted", "true"]
        parse_config(AdaptConfig, flags).validate()
    with pytest.raises(ValueError, match="accept_strata draws acceptance doors from a region's cells"):
        parse_config(AdaptConfig, ["--door-offset", "0.05", "--epg.accept_strata", "5"]).validate()


@pytest.mark.slow
def test_a_focused_run_logs_where_its_parent_failed_and_resumes_to_the_same_run(tmp_path):
    """Three tiny generations over the workspace: each row says how many cells it focused on and where the
    parent's probe failed (every failure, inside the region), which the next generations read back; a run
    stopped after one generation and resumed gives the same rows and policy."""
    import torch

    from epg_lerobot.cli.adapt import main
    from epg_lerobot.policies.loading import load_policy

    flags = [*TINY, "--door-region", "workspace", "--epg.focus_failed", "0.5", "--epg.probe_episodes", "4"]
    whole, resumed = tmp_path / "whole", tmp_path / "resumed"
    assert main([*flags, "--generations", "3", "--output_dir", str(whole)]) == 0
    assert main([*flags, "--generations", "1", "--output_dir", str(resumed)]) == 0
    assert main([*flags, "--generations", "3", "--output_dir", str(resumed), "--resume", "true"]) == 0

    def rows(out: Path) -> list[dict]:
        lines = (out / "metrics.jsonl").read_text().splitlines()
        return [{k: v for k, v in json.loads(line).items() if k != "wall_time"} for line in lines]

    assert rows(resumed) == rows(whole)
    torch.testing.assert_close(load_policy(resumed).policy.get_flat_params(), load_policy(whole).policy.get_flat_params())
    generations = rows(whole)[1:]
    assert generations[0]["focus_cells"] == 0  # nothing failed before the first generation
    for n, row in enumerate(generations):
        assert len(row[FAILED_KEY]) == row["probe_failures"] > 0  # 30 steps open no door
        assert all(WORKSPACE.region.contains((x, y, 0.0)) for x, y in row[FAILED_KEY])
        assert row["focus_cells"] == len(failure_focus(WORKSPACE, generations[:n], 0.5).cells)
    assert generations[1]["focus_cells"] > 0 and Path(whole / "test.json").exists()


@pytest.mark.slow
def test_stratified_validation_puts_one_door_in_each_cell_on_the_same_doors_every_generation(tmp_path):
    """--eval_strata 2 with 4 validation episodes: every validation, the start's included, meets each of the
    workspace's 2 x 2 cells once, on the same doors each time (a paired comparison for --keep_best); the
    training episodes, which run on the same env after them, keep the uniform doors of their seeds."""
    from epg_lerobot.cli.adapt import main
    from epg_lerobot.runlog import read_run_log

    flags = [*TINY, "--door-region", "workspace", "--eval_strata", "2", "--eval_episodes", "4", "--generations", "2"]
    assert main([*flags, "--log_episodes", "all", "--output_dir", str(tmp_path / "training")]) == 0
    training = read_run_log(tmp_path / "training" / "run.mcap").episodes
    env = DoorEnv(dataclasses.replace(WORKSPACE, horizon=30))
    try:  # the frames the env showed (the log's images), not what the log says: a fresh env, the uniform door
        for episode in training:
            assert episode.info["kind"] != "validation"
            np.testing.assert_array_equal(episode.images[0], env.reset(seed=episode.info["seed"])[0]["pixels"])
    finally:
        env.close()
    assert main([*flags, "--log_episodes", "eval", "--output_dir", str(tmp_path / "validation")]) == 0
    cells = [c for c in WORKSPACE.region.cells(2) if c.has_room()]
    by_generation: dict[int, list] = {}
    for episode in read_run_log(tmp_path / "validation" / "run.mcap").episodes:
        assert episode.info["kind"] == "validation"
        by_generation.setdefault(episode.info["generation"], []).append(episode.info["door_offset"])
    assert len(cells) == 4 and by_generation
    for doors in by_generation.values():
        assert sorted(next(i for i, c in enumerate(cells) if c.contains(d)) for d in doors) == [0, 1, 2, 3]
    assert len({json.dumps(d) for d in by_generation.values()}) == 1  # the same validation doors every time


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--door-offset", "0.05", "--eval_strata", "5"], "needs --door-region"),
        (["--door-region", "workspace", "--eval_strata", "11"], r"in \[0, 10\]"),
    ],
)
def test_stratified_validation_without_a_region_or_too_fine_is_refused(flags, message):
    from epg_lerobot.cli import parse_config
    from epg_lerobot.configs.adapt import AdaptConfig

    with pytest.raises(ValueError, match=message):
        parse_config(AdaptConfig, flags).validate()
