"""The fast (low-poly) policy images still show what the policy needs."""

import numpy as np

from epg_lerobot.envs.door import DoorEnv
from epg_lerobot.envs.render import MESH_FACE_BUDGET
from epg_lerobot.envs.scenario import DoorScenario


def first_frame(lowpoly: bool = True, **scenario) -> tuple[np.ndarray, DoorEnv]:
    env = DoorEnv(DoorScenario(jitter=0.0, **scenario), lowpoly=lowpoly)
    return env.reset(seed=0)[0]["pixels"].astype(int), env


def test_render_model_is_low_poly_but_looks_like_the_full_one():
    fast, env = first_frame(lowpoly=True)
    full, _ = first_frame(lowpoly=False)
    assert env._camera.model.mesh_facenum.max() <= MESH_FACE_BUDGET < env.model.mesh_facenum.max()
    assert np.abs(fast - full).mean() < 4.0  # intensity levels out of 255, averaged over the frame
    assert (np.abs(fast - full).max(axis=-1) > 40).mean() < 0.05


def test_the_door_and_handle_move_in_the_image_when_the_door_moves():
    nominal, _ = first_frame()
    shifted, _ = first_frame(door_offset="0.1")
    handle_moved, _ = first_frame(handle_offset="-0.06,0,0.05")
    assert (np.abs(nominal - shifted).max(axis=-1) > 30).sum() > 60
    assert (np.abs(nominal - handle_moved).max(axis=-1) > 30).sum() > 5


def test_the_gripper_is_visible():
    frame, env = first_frame()
    model = env._camera.model
    hand_bodies = {model.body(name).id for name in ("hand", "rightclaw", "leftclaw", "rightpad", "leftpad")}
    gripper_geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in hand_bodies]
    assert gripper_geoms
    model.geom_matid[gripper_geoms] = -1  # materials are shared with the arm: detach, then hide only these
    model.geom_rgba[gripper_geoms, 3] = 0.0
    without = env._camera.render(env.data).astype(int)
    assert (np.abs(frame - without).max(axis=-1) > 30).sum() >= 4
