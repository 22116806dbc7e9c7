import numpy as np
import pytest

from epg_lerobot.cli import normalize_flags, parse_config
from epg_lerobot.cli.record import RecordConfig
from epg_lerobot.envs.door import DoorEnv
from epg_lerobot.envs.scenario import NOMINAL_DOOR_POS, DoorScenario, ScenarioError, parse_offset


def test_offset_parsing_follows_the_cli_convention():
    assert parse_offset("0.05") == (0.05, 0.05, 0.0)
    assert parse_offset("0.05,-0.02,0") == (0.05, -0.02, 0.0)
    with pytest.raises(ScenarioError, match="one number"):
        parse_offset("0.1,0.2")
    with pytest.raises(ScenarioError, match="not a number"):
        parse_offset("left")


def test_kebab_case_flags_reach_the_config():
    assert normalize_flags(["--door-offset", "0.05", "--noise-std=0.3"]) == ["--door_offset", "0.05", "--noise_std=0.3"]
    cfg = parse_config(RecordConfig, ["--door-offset", "0.05", "--augment", "3", "--camera", "topview"])
    assert cfg.scenario.plain() == DoorScenario(door_offset="0.05", camera="topview", jitter=0.0) and cfg.augment == 3
    assert parse_config(RecordConfig, ["--camera", "topview"]).scenario.jitter == 0.0  # the demo's default kept with a scenario flag


@pytest.mark.parametrize(
    "kwargs, limit",
    [
        ({"door_offset": "0,0.2,0"}, r"door_offset y = 0.2 m is outside the Sawyer's door workspace \[-0.1, 0.12\]"),
        ({"door_offset": "0.3,0,0"}, "door_offset x = 0.3 m is outside"),
        ({"door_offset": "0,0,-0.02"}, "door_offset z = -0.02 m is outside"),
        ({"door_offset": "-0.08,-0.08,0"}, "runs into the arm"),
        ({"handle_offset": "0,0,-0.1"}, "mocap workspace on z"),
        ({"handle_offset": "0,0.01,0"}, "mounted on the door"),
        ({"handle_offset": "0.2,0,0"}, "door leaf"),
        ({"door_angle": -1.5}, "already satisfies"),
        ({"door_angle": 0.5}, "hinge range"),
        ({"jitter": 0.1}, "jitter"),
        ({"horizon": 900}, "max_path_length"),
        ({"camera": "nope"}, "camera"),
        ({"reward": "shaped"}, "sparse"),
    ],
)
def test_unsolvable_or_malformed_scenarios_name_their_limit(kwargs, limit):
    with pytest.raises(ScenarioError, match=limit):
        DoorScenario(**kwargs).validate()


@pytest.mark.parametrize("offset", [(0.05, 0.05, 0.0), (-0.1, 0.08, 0.02), (0.12, -0.05, 0.0)])
def test_door_offset_moves_door_handle_and_target_exactly(offset):
    nominal = DoorEnv(DoorScenario(jitter=0.0))
    shifted = DoorEnv(DoorScenario(door_offset=offset, jitter=0.0))
    nominal.reset(seed=0)
    shifted.reset(seed=0)
    for name in ("door", "door_link"):
        np.testing.assert_allclose(shifted.data.body(name).xpos - nominal.data.body(name).xpos, offset, atol=1e-9)
    np.testing.assert_allclose(shifted.data.geom("handle").xpos - nominal.data.geom("handle").xpos, offset, atol=1e-9)
    np.testing.assert_allclose(shifted.data.site("goal").xpos - nominal.data.site("goal").xpos, offset, atol=1e-9)
    np.testing.assert_allclose(shifted._mw._target_pos - nominal._mw._target_pos, offset, atol=1e-9)
    np.testing.assert_allclose(nominal.data.body("door").xpos, NOMINAL_DOOR_POS, atol=1e-9)


def test_handle_offset_and_door_angle_are_applied():
    base = DoorEnv(DoorScenario(jitter=0.0))
    moved = DoorEnv(DoorScenario(handle_offset="-0.05,0,0.04", door_angle=-0.3, jitter=0.0))
    base.reset(seed=0)
    moved.reset(seed=0)
    assert moved.data.joint("doorjoint").qpos[0] == pytest.approx(-0.3)
    np.testing.assert_allclose(moved.data.geom("handle").xpos, moved.scenario.handle_pos(-0.3), atol=2e-3)
    assert moved.data.geom("handle").xpos[2] - base.data.geom("handle").xpos[2] == pytest.approx(0.04, abs=1e-9)


def test_jitter_comes_from_the_seed():
    env = DoorEnv(DoorScenario(jitter=0.01))
    door = [env.reset(seed=s)[1]["door_pos"] for s in (1, 2, 1)]
    np.testing.assert_array_equal(door[0], door[2])
    assert not np.allclose(door[0], door[1])
    assert np.all(np.abs(door[0] - np.asarray(NOMINAL_DOOR_POS)) <= 0.01)
