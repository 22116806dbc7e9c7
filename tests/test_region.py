"""Door regions (issue #17): the grammar, validation naming the limit, episode seeds -> door positions, and
epg-eval's grid over a region (its JSON and heat map)."""

import json

import numpy as np
import pytest

from epg_lerobot.envs.door import DoorEnv
from epg_lerobot.envs.scenario import (
    DOOR_OFFSET_MIN_XY_SUM,
    DOOR_WORKSPACE,
    NOMINAL_DOOR_POS,
    REGION_STREAM,
    WORKSPACE_RANGES,
    DoorScenario,
    ScenarioError,
    parse_region,
    region_file_name,
)


def test_region_grammar_reads_workspace_boxes_and_fixed_axes():
    workspace = parse_region("workspace")
    assert workspace.low == tuple(r[0] for r in WORKSPACE_RANGES) and workspace.high == tuple(r[1] for r in WORKSPACE_RANGES)
    box = parse_region("-0.05:0.1, 0:0.05, 0.01")
    assert box.low == (-0.05, 0.0, 0.01) and box.high == (0.1, 0.05, 0.01)
    assert region_file_name("-0.05:0.1, 0:0.05, 0.01") == "-0.05to0.1_0to0.05_0.01" and region_file_name("workspace") == "workspace"


@pytest.mark.parametrize(
    ("region", "limit"),
    [
        ("0:0.2,0,0", "x range [0.0, 0.2] m leaves the Sawyer's door workspace [-0.1, 0.15]"),
        ("0,0,0:0.05", "z range [0.0, 0.05] m leaves"),
        ("-0.1:-0.08,-0.1:-0.05,0", "wholly where x + y < -0.1"),
        ("0.1:0,0,0", "low <= high"),
        ("0:0.1,0:0.1", "three ranges"),
        ("a:b,0,0", "is not 'low:high'"),
    ],
)
def test_regions_outside_the_workspace_or_malformed_are_refused_naming_the_limit(region, limit):
    with pytest.raises(ScenarioError, match=limit.replace("[", r"\[").replace("+", r"\+")):
        DoorScenario(door_region=region).validate()


def test_episode_seeds_give_the_same_door_inside_the_region_and_cover_it():
    scenario = DoorScenario(door_region="workspace").validate()
    offsets = np.array([scenario.episode_door_offset(seed, None) for seed in range(2000)])
    again = np.array([scenario.episode_door_offset(seed, None) for seed in range(2000)])
    np.testing.assert_array_equal(offsets, again)
    low, high = np.array(scenario.region.low), np.array(scenario.region.high)
    assert (offsets >= low).all() and (offsets <= high).all()
    assert (offsets[:, 0] + offsets[:, 1] >= DOOR_OFFSET_MIN_XY_SUM).all()
    span = offsets.max(0) - offsets.min(0)
    assert (span > 0.9 * (high - low)).all()  # spread over the whole box, not stuck near one point
    assert len({tuple(o) for o in offsets}) == 2000


def test_the_env_puts_each_episodes_door_where_its_seed_says():
    scenario = DoorScenario(door_region="-0.05:0.1,-0.05:0.1,0", jitter=0.0)
    env = DoorEnv(scenario)
    try:
        for seed in (3, 4, 3):
            _, info = env.reset(seed=seed)
            np.testing.assert_allclose(info["door_pos"], np.array(NOMINAL_DOOR_POS) + scenario.episode_door_offset(seed, None))
            np.testing.assert_allclose(env.data.body("door").xpos, info["door_pos"], atol=1e-9)
    finally:
        env.close()
    plain = DoorScenario(door_offset=(0.05, 0.05, 0.0))  # no region: door_offset, whatever the seed
    assert plain.episode_door_offset(1, None).tolist() == plain.episode_door_offset(2, None).tolist() == [0.05, 0.05, 0.0]


@pytest.mark.slow
def test_epg_eval_grid_writes_every_cell_and_a_heat_map(tmp_path, capsys):
    from PIL import Image

    from epg_lerobot.cli.eval import main

    out = tmp_path / "grid.json"
    region = "-0.1:0.1,-0.1:0.1,0"  # the low-left cell's centre (-0.05, -0.05) sums to -0.1: inside, just
    flags = ["--policy.path", "policies/door_bc", "--door-region", region, "--grid", "2", "--episodes", "2", "--workers", "0"]
    assert main([*flags, "--output_json", str(out)]) == 0
    report = json.loads(out.read_text())
    grid = report["grid"]
    assert grid["n"] == 2 and grid["cells_inside"] == 4 and len(report["results"]) == 4
    assert [c["door_offset"] for c in grid["cells"]] == [[-0.05, -0.05, 0.0], [0.05, -0.05, 0.0], [-0.05, 0.05, 0.0], [0.05, 0.05, 0.0]]
    assert all(c["result"]["episodes"] == 2 for c in grid["cells"])
    rates = [c["result"]["success_rate"] for c in grid["cells"]]
    assert grid["mean_success"] == pytest.approx(np.mean(rates)) and grid["min_success"] == min(rates)
    assert Image.open(out.with_suffix(".png")).size[0] > 300
    assert "lowest cell" in capsys.readouterr().out
    with pytest.raises(ValueError, match="--grid needs a --door-region"):
        _scenarios(["--grid", "3"])


@pytest.mark.slow
def test_the_scripted_expert_is_evaluated_on_the_policys_held_out_episodes(tmp_path, capsys):
    """--policy.path expert: the same cells, the same seeds (and so the same doors), logged and replayable;
    the expert reads the true door pose and opens it wherever the workspace was measured."""
    from epg_lerobot.cli.eval import main
    from epg_lerobot.runlog import read_run_log

    flags = ["--door-region", "0.05:0.15,0.02:0.12,0", "--grid", "2", "--episodes", "2", "--workers", "0"]
    logs = {who: tmp_path / f"{who}.mcap" for who in ("expert", "bc")}
    for who, path in (("expert", "expert"), ("bc", "policies/door_bc")):
        assert main(["--policy.path", path, *flags, "--output_json", str(tmp_path / f"{who}.json"), "--log_mcap", str(logs[who])]) == 0
    expert, bc = (json.loads((tmp_path / f"{who}.json").read_text()) for who in ("expert", "bc"))
    assert expert["policy"] == "expert" and expert["grid"]["min_success"] == 1.0 > bc["grid"]["mean_success"]
    seeds = {who: [ep.info["seed"] for ep in read_run_log(path).episodes] for who, path in logs.items()}
    assert seeds["expert"] == seeds["bc"] and len(seeds["bc"]) == 8
    assert main(["--env", "Swimmer-v5", "--policy.path", "expert"]) == 2
    assert "the door's scripted expert" in capsys.readouterr().err


def _scenarios(flags):
    from epg_lerobot.cli import parse_config
    from epg_lerobot.cli.eval import EvalConfig

    return parse_config(EvalConfig, flags).scenarios()


def test_grid_cells_outside_the_workspace_are_listed_but_not_run():
    scenarios = _scenarios(["--door-region", "workspace", "--grid", "5"])
    assert len(scenarios) == 22  # 3 of the 25 centres have x + y < -0.10
    assert all(s.door_region is None and sum(s.door_offset[:2]) >= DOOR_OFFSET_MIN_XY_SUM for s in scenarios)


def test_uniform_grid_cells_tile_the_region_to_its_edges_and_draw_inside_their_cell():
    """--grid_draw uniform: each cell a region of its own, the cells tiling the whole region (edges and corners
    included), a cell cut by the workspace's x + y line run where any of it is inside, each episode's door
    drawn inside its cell and the region, the same for the same seed."""
    region = DOOR_WORKSPACE
    scenarios = _scenarios(["--door-region", "workspace", "--grid", "5", "--grid_draw", "uniform"])
    assert len(scenarios) == 24  # the low-left corner cell lies wholly below x + y = -0.10; its two neighbours are cut
    boxes = [s.region for s in scenarios]
    assert min(b.low[0] for b in boxes) == region.low[0] and max(b.high[0] for b in boxes) == pytest.approx(region.high[0])
    assert min(b.low[1] for b in boxes) == region.low[1] and max(b.high[1] for b in boxes) == pytest.approx(region.high[1])
    for scenario, box in zip(scenarios, boxes, strict=True):
        offsets = [scenario.episode_offset(seed) for seed in range(10)]
        assert all(box.contains(o) and region.contains(o) for o in offsets)
        np.testing.assert_array_equal(offsets[3], scenario.episode_offset(3))
    corner = scenarios[-1].region  # the far corner cell reaches the region's corner
    assert corner.high[:2] == pytest.approx(region.high[:2])


@pytest.mark.slow
def test_epg_eval_uniform_grid_reports_each_cell_its_box_and_the_lowest(tmp_path):
    from epg_lerobot.cli.eval import main

    out = tmp_path / "grid.json"
    flags = ["--policy.path", "expert", "--door-region", "0.05:0.15,0.02:0.12,0", "--grid", "2", "--grid_draw", "uniform"]
    assert main([*flags, "--episodes", "2", "--workers", "0", "--output_json", str(out)]) == 0
    grid = json.loads(out.read_text())["grid"]
    assert grid["draw"] == "uniform" and grid["cells_inside"] == 4
    assert [c["box"] for c in grid["cells"]] == [
        "0.05:0.1,0.02:0.07,0:0",
        "0.1:0.15,0.02:0.07,0:0",
        "0.05:0.1,0.07:0.12,0:0",
        "0.1:0.15,0.07:0.12,0:0",
    ]
    assert all(c["result"]["episodes"] == 2 for c in grid["cells"]) and grid["min_success"] == 1.0  # the expert opens them all
    with pytest.raises(SystemExit):  # draccus refuses another draw, naming the choices
        main([*flags[:-1], "edges"])


def test_a_region_runs_log_names_and_replays_each_episodes_door(tmp_path):
    """The viewer's episode picker shows where each episode's door stood, and the log replays it there."""
    from epg_lerobot.envs.rollout import EpisodeJob, collect_episodes
    from epg_lerobot.envs.vector import make_image_pool
    from epg_lerobot.runlog import RunLogWriter, read_run_log

    scenario = DoorScenario(door_region="workspace", horizon=5)
    envs = make_image_pool([scenario])
    try:
        episodes = collect_episodes(envs, [EpisodeJob(seed) for seed in (21, 22)], lambda obs, _: np.zeros((len(obs["pixels"]), 4)))
    finally:
        envs.close()
    writer = RunLogWriter(tmp_path / "run.mcap", scenario, {"algo": "test"})
    for episode in episodes:
        writer.write_episode(episode, "eval", generation=0)
    writer.close()
    log = read_run_log(tmp_path / "run.mcap")
    door_body = log.body_names.index("door")
    for logged, seed in zip(log.episodes, (21, 22), strict=True):
        offset = scenario.episode_door_offset(seed, None)
        assert logged.info["door_offset"] == offset.tolist()
        assert "@ door " + ",".join(f"{v:+.3f}" for v in offset) in logged.label
        jitter = logged.poses[0][door_body, :3] - (np.array(NOMINAL_DOOR_POS) + offset)
        assert np.abs(jitter).max() <= scenario.jitter + 1e-9  # the replayed door stands at the drawn offset
    assert log.episodes[0].info["door_offset"] != log.episodes[1].info["door_offset"]


@pytest.mark.slow
def test_a_curriculum_trains_and_validates_on_growing_stages_and_resumes_on_its_stage(tmp_path):
    from epg_lerobot.cli.adapt import main
    from epg_lerobot.curriculum import stage_scenario
    from epg_lerobot.runlog import read_run_log

    out = tmp_path / "run"
    short = ["--horizon", "10", "--epg.population", "2", "--epg.episodes_per_individual", "1", "--eval_episodes", "2"]
    curriculum = ["--door-region", "workspace", "--curriculum.start", "0.5", "--curriculum.widen_at", "0"]
    flags = [*short, *curriculum, "--workers", "0", "--test_episodes", "0", "--log_episodes", "all"]
    assert main([*flags, "--generations", "2", "--output_dir", str(out)]) == 0
    assert main([*flags, "--generations", "3", "--output_dir", str(out), "--resume", "true"]) == 0
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["region_fraction"] for r in rows] == [0.5, 0.5, 0.75, 1.0]  # widen_at 0: after every generation
    assert rows[-1]["train_region"] == "workspace"
    full = DoorScenario(door_region="workspace")
    for episode in read_run_log(out / "run.mcap").episodes:  # every training episode's door inside its stage
        fraction = rows[episode.info["generation"] + 1]["region_fraction"]
        assert stage_scenario(full, fraction).region.contains(episode.info["door_offset"])
    with pytest.raises(ValueError, match="needs a --door-region"):
        _adapt_config(["--door-offset", "0", "--curriculum.start", "0.5"]).validate()


def test_a_curriculum_widens_on_mastery_and_retreats_halfway_from_a_stage_that_solves_nothing():
    from epg_lerobot.curriculum import CurriculumConfig

    curriculum = CurriculumConfig(start=0.25)
    assert curriculum.next_stage(0.25, 0.0, 0.9) == (0.5, 0.25)  # mastered: widen
    assert curriculum.next_stage(0.5, 0.25, 0.4) == (0.5, 0.25)  # some success: stay and learn
    assert curriculum.next_stage(0.5, 0.25, 0.0) == (0.375, 0.25)  # nothing: halfway back
    assert curriculum.next_stage(0.28125, 0.25, 0.0) == (0.28125, 0.25)  # widen_by / 8 beyond the mastered: no further
    assert curriculum.next_stage(1.0, 0.75, 1.0) == (1.0, 1.0)
    assert CurriculumConfig(start=0.25, retreat=False).next_stage(0.5, 0.25, 0.0) == (0.5, 0.25)


@pytest.mark.slow
def test_a_curriculum_to_one_offset_walks_the_door_out_to_it(tmp_path):
    """Without a region the stages are offsets on the line from the demo's door to --door-offset; the test
    episodes stand at the offset itself."""
    from epg_lerobot.cli.adapt import main
    from epg_lerobot.runlog import read_run_log

    out = tmp_path / "run"
    short = ["--horizon", "10", "--epg.population", "2", "--epg.episodes_per_individual", "1", "--eval_episodes", "2"]
    flags = [*short, "--door-offset", "0.04,0.02,0", "--curriculum.start", "0.5", "--curriculum.widen_at", "0"]
    assert (
        main([*flags, "--workers", "0", "--test_episodes", "1", "--log_episodes", "all", "--generations", "3", "--output_dir", str(out)])
        == 0
    )
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["region_fraction"] for r in rows] == [0.5, 0.5, 0.75, 1.0]  # a row: the stage its generation trained on
    np.testing.assert_allclose([r["train_offset"] for r in rows], [[0.02, 0.01, 0], [0.02, 0.01, 0], [0.03, 0.015, 0], [0.04, 0.02, 0]])
    for episode in read_run_log(out / "run.mcap").episodes:  # every training episode's door at its stage's offset
        np.testing.assert_allclose(episode.info["door_offset"], rows[episode.info["generation"] + 1]["train_offset"])
    assert json.loads((out / "test.json").read_text())["scenario"]["door_offset"] == [0.04, 0.02, 0.0]


def _adapt_config(flags):
    from epg_lerobot.cli import parse_config
    from epg_lerobot.configs.adapt import AdaptConfig

    return parse_config(AdaptConfig, flags)


@pytest.mark.slow
def test_a_start_that_solves_nothing_begins_a_curriculum_unless_told_not_to(tmp_path):
    """A policy that solves none of its validation episodes (here: 10 steps are too few to open the door) gets
    a curriculum from --curriculum.unsolved_start; 0 keeps the run on the scenario itself."""
    from epg_lerobot.cli.adapt import main

    short = ["--horizon", "10", "--epg.population", "2", "--epg.episodes_per_individual", "1", "--eval_episodes", "2"]
    flags = [*short, "--door-offset", "0.04", "--workers", "0", "--test_episodes", "0", "--generations", "1"]
    assert main([*flags, "--output_dir", str(tmp_path / "auto")]) == 0
    assert main([*flags, "--curriculum.unsolved_start", "0", "--output_dir", str(tmp_path / "off")]) == 0
    auto, off = ([json.loads(line) for line in (tmp_path / name / "metrics.jsonl").read_text().splitlines()] for name in ("auto", "off"))
    assert auto[0]["success_rate"] == 0 and "region_fraction" not in auto[0]  # measured on the scenario itself
    assert auto[1]["region_fraction"] == 0.25 and auto[1]["train_offset"] == pytest.approx([0.01, 0.01, 0.0])
    assert all("region_fraction" not in row for row in off)
    with pytest.raises(ValueError, match="--curriculum.unsolved_start must be in"):
        _adapt_config(["--curriculum.unsolved_start", "1.5"]).validate()
    later = ["--curriculum.unsolved_after", "1", "--generations", "2", "--output_dir", str(tmp_path / "after")]
    assert main([*flags[:-2], *later]) == 0  # one generation at the target first; it finds nothing, then the stages
    after = [json.loads(line) for line in (tmp_path / "after" / "metrics.jsonl").read_text().splitlines()]
    assert after[1]["fitness_max"] == 0 and "region_fraction" not in after[1] and after[2]["region_fraction"] == 0.25


@pytest.mark.slow
def test_keep_best_under_a_curriculum_validates_its_last_policy_at_the_target_where_the_stages_stop_short(tmp_path):
    """--keep_best beside the curriculum a start that solves nothing begins: a nearer stage is easier, so its
    validations do not compete; where the stages end short of the target, the last policy is validated there
    once and competes with the start (ties: the later), so the run does not return the start by default."""
    import torch

    from epg_lerobot.cli.adapt import main
    from epg_lerobot.policies.loading import load_policy

    short = ["--horizon", "10", "--epg.population", "2", "--epg.episodes_per_individual", "1", "--eval_episodes", "2"]
    flags = [*short, "--door-offset", "0.04", "--workers", "0", "--test_episodes", "1", "--curriculum.widen_at", "0"]
    out = tmp_path / "best"
    assert main([*flags, "--reward", "progress", "--generations", "2", "--keep_best", "true", "--output_dir", str(out)]) == 0
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r.get("region_fraction", 1.0) for r in rows] == [1.0, 0.25, 0.5]  # the start at the target, then two stages
    report = json.loads((out / "test.json").read_text())
    assert report["tested_generation"] == 1 and report["best_validation"]["validated_after_the_stages"]
    assert report["validation_after_the_stages"] == {"generation": 1, "success_rate": report["best_validation"]["success_rate"]}
    kept, start = (load_policy(path).policy.get_flat_params() for path in (out / "pretrained_model", "policies/door_bc"))
    assert not torch.equal(kept, start)


@pytest.mark.slow
def test_keep_best_with_an_explicit_curriculum_validates_the_start_at_the_target_too(tmp_path):
    """--keep_best with --curriculum.start: the start validates on the first stage (row -1) and once at the target,
    both counted in row -1's steps; the target's one competes, and test.json keeps it, won or lost."""
    from epg_lerobot.cli.adapt import main

    short = ["--horizon", "10", "--epg.population", "2", "--epg.episodes_per_individual", "1", "--eval_episodes", "2"]
    flags = [*short, "--door-offset", "0.04", "--workers", "0", "--test_episodes", "1", "--curriculum.start", "0.25"]
    out = tmp_path / "start"
    assert main([*flags, "--reward", "progress", "--generations", "1", "--keep_best", "true", "--output_dir", str(out)]) == 0
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert rows[0]["region_fraction"] == 0.25 and rows[0]["eval_env_steps"] == 2 * 2 * 10  # two validations of 2 x 10 steps
    report = json.loads((out / "test.json").read_text())
    start = report["validation_of_the_start_at_the_target"]
    assert start == {"generation": -1, "success_rate": 0.0}  # 10 steps open no door
    after = {**report.get("validation_after_the_stages", {}), "validated_after_the_stages": True}
    assert report["best_validation"] in (start, after)  # ties: the later
    assert main([*flags, "--generations", "1", "--output_dir", str(tmp_path / "plain")]) == 0  # without --keep_best: one validation
    assert json.loads((tmp_path / "plain" / "metrics.jsonl").read_text().splitlines()[0])["eval_env_steps"] == 2 * 10


def test_a_curriculum_waits_for_generations_that_found_nothing():
    from epg_lerobot.curriculum import CurriculumConfig

    after_two = CurriculumConfig(unsolved_after=2)
    assert after_two.blind([{"fitness_max": 0.0}, {"fitness_max": 0.0}])
    assert not after_two.blind([{"fitness_max": 0.0}, {"fitness_max": 0.25}]), "one individual succeeded once"
    assert not after_two.blind([{"fitness_max": 0.0}]), "not yet two generations"
    assert not after_two.blind([{"fitness_max": 0.0}] * 3), "decided once, after the second"
    assert not after_two.blind([{}, {}]), "a generation without a fitness (PPO) is no evidence"
    assert not CurriculumConfig().blind([{"fitness_max": 0.0}]), "0: decided at the start, not here"
    with pytest.raises(ValueError, match="--curriculum.unsolved_after counts generations"):
        CurriculumConfig(unsolved_after=-1).validate()


def test_the_target_budget_counts_steps_at_the_target_and_caps_the_stages():
    from epg_lerobot.curriculum import budget_spent, steps_at_target

    rows = [{"env_steps": 0}, {"env_steps": 300, "region_fraction": 0.25}, {"env_steps": 500, "region_fraction": 1.0}, {"env_steps": 650}]
    assert steps_at_target(rows) == 350  # 200 at the target, then 150 in a row without a curriculum (all at the target)
    assert budget_spent(1000, False, 1000, 0) and not budget_spent(1000, False, 999, 999)  # off: every step counts
    assert not budget_spent(1000, True, 1500, 999) and budget_spent(1000, True, 1500, 1000)
    assert budget_spent(1000, True, 2000, 0), "the stages before the target: at most --env_steps more"


@pytest.mark.slow
def test_a_curriculum_under_the_target_budget_runs_past_env_steps(tmp_path):
    """10 steps never open the door, so the curriculum never reaches the target: with --curriculum.target_budget
    (the default) the run spends up to twice --env_steps on its stages, without it --env_steps."""
    from epg_lerobot.cli.adapt import main

    short = ["--horizon", "10", "--epg.population", "2", "--epg.episodes_per_individual", "1", "--eval_episodes", "1"]
    flags = [*short, "--door-offset", "0.04", "--workers", "0", "--test_episodes", "0", "--env_steps", "60"]
    ends = {}
    for name, extra in (("plain", ["--curriculum.target_budget", "false"]), ("target", [])):
        assert main([*flags, *extra, "--output_dir", str(tmp_path / name)]) == 0
        rows = [json.loads(line) for line in (tmp_path / name / "metrics.jsonl").read_text().splitlines()]
        assert rows[-1]["region_fraction"] < 1
        ends[name] = rows[-1]["env_steps"], rows[-2]["env_steps"]
    assert ends["plain"][0] >= 60 > ends["plain"][1]
    assert ends["target"][0] >= 120 > ends["target"][1]


def test_stratified_seeds_visit_every_cell_once_per_run_inside_the_region():
    """--region_strata N: any run of consecutive seeds as long as the cells with room puts one door in each
    (the corner cells included), every door inside its cell and the region, the same door for the same seed;
    0 keeps the uniform draws as they were."""
    region = DOOR_WORKSPACE
    cells = [c for c in region.cells(5) if c.has_room()]
    scenario = DoorScenario(door_region="workspace", region_strata=5).validate()
    for first in (0, 1000, 10_000_007):  # a recording seed block, a test seed block: any start
        offsets = [scenario.episode_door_offset(seed, None) for seed in range(first, first + len(cells))]
        assert all(region.contains(o) for o in offsets)
        hits = sorted(next(i for i, c in enumerate(cells) if c.contains(o)) for o in offsets)
        assert hits == list(range(len(cells)))
    np.testing.assert_array_equal(scenario.episode_door_offset(17, None), scenario.episode_door_offset(17, None))
    uniform = DoorScenario(door_region="workspace")
    assert uniform.episode_door_offset(5, None).tolist() == list(region.draw(np.random.default_rng([REGION_STREAM, 5])))
    short = [scenario.episode_door_offset(seed, None) for seed in range(6)]  # a short run spreads over the rows
    assert len({round(o[1], 6) > region.low[1] + (region.high[1] - region.low[1]) / 2 for o in short}) == 2


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        ({"region_strata": 3}, "needs a --door-region"),
        ({"region_strata": 11, "door_region": "workspace"}, r"outside \[0, 10\]"),
    ],
)
def test_region_strata_without_a_region_or_too_fine_is_refused(flags, message):
    with pytest.raises(ScenarioError, match=message):
        DoorScenario(**flags).validate()


def test_epg_eval_grid_refuses_strata_its_cells_already_are():
    with pytest.raises(ValueError, match="without --region_strata"):
        _scenarios(["--door-region", "workspace", "--grid", "5", "--region_strata", "5"])


def test_a_scene_curriculum_walks_the_handle_and_the_angle_out_and_keeps_the_region():
    from epg_lerobot.curriculum import CurriculumConfig

    target = DoorScenario(door_region="workspace", handle_offset=(-0.08, 0.0, 0.0), door_angle=-0.2)
    scene = CurriculumConfig(start=0.25, walks="scene")
    stage = scene.stage(target, 0.25)
    assert tuple(stage.handle_offset) == pytest.approx((-0.02, 0.0, 0.0)) and stage.door_angle == pytest.approx(-0.05)
    assert stage.door_region == "workspace" and scene.stage(target, 1.0) is target
    assert CurriculumConfig(start=0.25).stage(target, 0.25).handle_offset == target.handle_offset  # place: the region shrinks
    assert scene.can_stage(target) and not scene.can_stage(DoorScenario(door_region="workspace"))
    flags = ["--door-region", "workspace", "--curriculum.start", "0.5", "--curriculum.walks", "scene"]
    _adapt_config([*flags, "--handle-offset=-0.08,0,0"]).validate()
    with pytest.raises(ValueError, match="walks scene needs a door whose handle is moved or which starts ajar"):
        _adapt_config(flags).validate()


@pytest.mark.slow
def test_a_scene_curriculum_trains_on_a_nearer_handle_and_tests_on_the_target(tmp_path):
    from epg_lerobot.cli.adapt import main

    out = tmp_path / "run"
    short = ["--horizon", "10", "--epg.population", "2", "--epg.episodes_per_individual", "1", "--eval_episodes", "2"]
    scene = ["--handle-offset=-0.08,0,0", "--curriculum.start", "0.5", "--curriculum.walks", "scene", "--curriculum.widen_at", "0"]
    assert main([*short, *scene, "--workers", "0", "--test_episodes", "1", "--generations", "2", "--output_dir", str(out)]) == 0
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["region_fraction"] for r in rows] == [0.5, 0.5, 0.75]
    np.testing.assert_allclose([r["train_handle_offset"][0] for r in rows], [-0.04, -0.04, -0.06])
    assert all(r["train_offset"] == [0.05, 0.05, 0.0] for r in rows)  # the place stays the target's (the default offset)
    assert json.loads((out / "test.json").read_text())["scenario"]["handle_offset"] == [-0.08, 0.0, 0.0]
