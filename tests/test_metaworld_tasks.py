"""Every Meta-World v3 task (issue #31, the groundwork): the names are Meta-World's, an unknown one is refused
with the closest, and every task builds the way LeRobot builds it, renders through the one-draw-call camera
close to MuJoCo's own renderer, and its scripted expert solves it at nominal."""

import pytest

from epg_lerobot.envs.task_names import MT10, TASKS, check_task
from epg_lerobot.seeds import TEST


def test_the_task_names_are_metaworlds():
    import metaworld

    assert TASKS == tuple(sorted(metaworld.ALL_V3_ENVIRONMENTS)) and len(TASKS) == 50
    assert MT10 == tuple(metaworld.MT10().train_classes)


@pytest.mark.parametrize(
    ("name", "closest"), [("drawer-opn-v3", "drawer-open-v3"), ("drawer-open", "drawer-open-v3"), ("pick-place-v2", "pick-place-v3")]
)
def test_an_unknown_task_is_refused_with_the_closest_names(name, closest):
    with pytest.raises(ValueError, match=f"unknown Meta-World task '{name}'; the closest: .*{closest}"):
        check_task(name)
    assert check_task(closest) == closest


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_every_task_builds_renders_and_its_expert_solves_it_as_recorded(task):
    """Each task builds, its frames (corner4's and its policy camera's) are close to MuJoCo's, and its expert
    repeats the committed record on the first 3 test seeds (the same seed, the same scene and outcome), a record
    of >= 85% over 100 seeds whose frame is its policy camera's."""
    import json
    from pathlib import Path

    from epg_lerobot.envs.metaworld_tasks import (
        expert_episode,
        frame_agreement,
        make_task_env,
        policy_frame_and_mujocos,
        reset_placed,
        scripted_policy,
    )
    from epg_lerobot.envs.task_scenario import policy_camera

    record = json.loads((Path(__file__).parents[1] / "experiments" / "metaworld_tasks" / f"{task}.json").read_text())
    env = make_task_env(task)
    try:
        episodes = [expert_episode(env, scripted_policy(task), TEST.start + k) for k in range(3)]
        reset_placed(env, None, TEST.start)
        frames = {camera: policy_frame_and_mujocos(env, camera) for camera in {"corner4", policy_camera(task)}}  # once each
    finally:
        env.close()
    (fast, full), (seen, seen_full) = frames["corner4"], frames[policy_camera(task)]
    assert fast.shape == full.shape == (48, 48, 3) and fast.std() > 10  # a picture, not a blank
    assert frame_agreement(fast, full) > 0.9
    # topview sees the textured table and floor lit above 1, where MuJoCo clamps before the texture and we after
    # (render.py): 0.78-0.82 of its pixels agree
    assert seen.std() > 10 and frame_agreement(seen, seen_full) > 0.75
    assert record["camera"] == policy_camera(task)
    assert [e.seed for e in episodes if not e.success] == [s for s in record["failed_seeds"] if s < TEST.start + 3]
    assert record["expert_success_rate"] >= 0.85


def test_every_policy_camera_renders_the_way_mujocos_renderer_sees_it():
    """Each camera the sweep may choose, on one task: close to MuJoCo's frame, and closer upright than turned
    by 180 degrees (only the corner cameras are mounted rolled: turning topview's frame too compared it upside
    down, 0.50 of its pixels agreeing)."""
    from epg_lerobot.envs.metaworld_tasks import frame_agreement, make_task_env, policy_frame_and_mujocos, reset_placed
    from epg_lerobot.envs.scenario import CAMERAS

    env = make_task_env("pick-place-v3")
    try:
        reset_placed(env, None, TEST.start)
        frames = {camera: policy_frame_and_mujocos(env, camera) for camera in CAMERAS}
    finally:
        env.close()
    for camera, (fast, full) in frames.items():
        assert frame_agreement(fast, full) > 0.75, camera
        assert frame_agreement(fast, full) > frame_agreement(fast, full[::-1, ::-1]) + 0.05, camera


# the drawer only along x: its range is one y, and moved in y its handle does not follow rigidly (measured: +5 cm
# of drawer gives -1.7 cm of handle), which is what a task's measured workspace must say
PLACED = [("pick-place-v3", (0.05, 0.05, 0.0)), ("door-open-v3", (0.05, 0.05, 0.0)), ("drawer-open-v3", (0.05, 0.0, 0.0))]


@pytest.mark.parametrize(("task", "offset"), PLACED)
def test_an_object_offset_moves_the_object_by_that_much(task, offset):
    """Placement goes through Meta-World's own reset vector: the object the observation reports moves rigidly
    with the offset, and the same seed gives the same scene."""
    import numpy as np

    from epg_lerobot.envs.metaworld_tasks import make_task_env, placed, reset_placed

    env = make_task_env(task)
    try:
        at_nominal = reset_placed(env, placed(env, seed=TEST.start), TEST.start)[0][4:7]
        again = reset_placed(env, placed(env, seed=TEST.start), TEST.start)[0][4:7]
        shifted = reset_placed(env, placed(env, offset, seed=TEST.start), TEST.start)[0][4:7]
    finally:
        env.close()
    np.testing.assert_array_equal(at_nominal, again)
    np.testing.assert_allclose(shifted - at_nominal, offset, atol=1e-3)


def test_a_scene_the_task_rejects_is_refused_not_spun_on():
    """box-close resamples until lid and box are 25 cm apart: its range's centre is closer, so the nominal is
    set_task's scene, and a fixed vector that stays too close is refused at once instead of looping forever."""
    import numpy as np

    from epg_lerobot.envs.metaworld_tasks import SceneRejected, make_task_env, nominal, placed, randomization, reset_placed

    env = make_task_env("box-close-v3")
    try:
        low, high = randomization(env)
        assert not np.array_equal(nominal(env), (low + high) / 2)
        reset_placed(env, placed(env, seed=TEST.start), TEST.start)  # the nominal scene resets
        with pytest.raises(SceneRejected, match="rejects the reset vector"):
            reset_placed(env, (low + high) / 2, TEST.start)
    finally:
        env.close()


STATE = ("qpos", "qvel", "act", "mocap_pos", "mocap_quat", "ctrl", "qacc_warmstart", "xpos", "geom_xpos")
MODEL_EDITS = ("body_pos", "body_quat", "site_pos", "geom_pos")
QUICK = ("door-open-v3", "box-close-v3", "pick-place-v3")  # the door, a task that rejects scenes, one with a goal


@pytest.mark.parametrize("task", [t if t in QUICK else pytest.param(t, marks=pytest.mark.slow) for t in TASKS])
def test_the_lean_reset_is_bitwise_metaworlds_reset(task):
    """The task reset by lean_reset, then again from the same seed by Meta-World (each from mid-episode; lean first,
    so its model edits are its own), and stepped alike after each: equal observations, physics state and model
    edits to the last bit."""
    import numpy as np

    from epg_lerobot.envs.metaworld_tasks import lean_reset, make_task_env

    env = make_task_env(task)
    actions = np.random.default_rng(0).uniform(-1, 1, (10, 4)).astype(np.float32)

    def episode(reset) -> list[np.ndarray]:
        env.seed(3)
        trace = [reset()[0]] + [env.step(action)[0] for action in actions]
        return trace + [getattr(env.data, f).copy() for f in STATE] + [getattr(env.model, f).copy() for f in MODEL_EDITS]

    for lean, reference in zip(episode(lambda: lean_reset(env)), episode(env.reset), strict=True):
        np.testing.assert_array_equal(lean, reference)
