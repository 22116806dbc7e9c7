"""The fast policy images (one draw call, hull meshes) still show what the policy needs."""

import copy

import mujoco
import numpy as np

from epg_lerobot.envs.door import DoorEnv
from epg_lerobot.envs.render import CameraRenderer
from epg_lerobot.envs.scenario import DoorScenario


def first_frame(**scenario) -> tuple[np.ndarray, DoorEnv]:
    env = DoorEnv(DoorScenario(jitter=0.0, **scenario))
    return env.reset(seed=0)[0]["pixels"].astype(int), env


def mujoco_frame(env: DoorEnv) -> np.ndarray:
    """MuJoCo's own renderer on the full meshes (shadows and reflections off), flipped upright like ours."""
    renderer = mujoco.Renderer(env.model, 48, 48)
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
    renderer.update_scene(env.data, camera=env.scenario.camera)
    frame = renderer.render()[::-1, ::-1].astype(int)
    renderer.close()
    return frame


def red(frame: np.ndarray) -> np.ndarray:
    return (frame[..., 0] > frame[..., 1] + 40) & (frame[..., 0] > frame[..., 2] + 40)


def test_a_few_triangles_look_like_mujocos_full_render():
    fast, env = first_frame()
    full = mujoco_frame(env)
    assert env._camera.num_indices // 3 < 2000 < env.model.mesh_facenum.sum()
    assert np.abs(fast - full).mean() < 16.0  # flat colours instead of textures and specular highlights
    assert (np.abs(fast - full).max(axis=-1) > 60).mean() < 0.06
    arm_fast, arm_full = red(fast), red(full)  # the Sawyer is red: its silhouette is where MuJoCo draws it
    assert arm_full.sum() > 200 and (arm_fast & arm_full).sum() / (arm_fast | arm_full).sum() > 0.8


def test_the_door_and_handle_move_in_the_image_when_the_door_moves():
    nominal, _ = first_frame()
    shifted, _ = first_frame(door_offset="0.1")
    handle_moved, _ = first_frame(handle_offset="-0.06,0,0.05")
    assert (np.abs(nominal - shifted).max(axis=-1) > 30).sum() > 60
    assert (np.abs(nominal - handle_moved).max(axis=-1) > 30).sum() > 5


def test_the_gripper_is_visible():
    frame, env = first_frame()
    model = copy.deepcopy(env.model)
    hand_bodies = {model.body(name).id for name in ("hand", "rightclaw", "leftclaw", "rightpad", "leftpad")}
    gripper_geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in hand_bodies]
    assert gripper_geoms
    model.geom_matid[gripper_geoms] = -1  # materials are shared with the arm: detach, then hide only these
    model.geom_rgba[gripper_geoms, 3] = 0.0
    without = CameraRenderer(model, env.scenario.camera, 48).render(env.data).astype(int)
    assert (np.abs(frame - without).max(axis=-1) > 30).sum() >= 4


def test_a_fixed_cameras_view_set_once_renders_the_same_bits_as_set_every_frame():
    env = DoorEnv(DoorScenario())
    env.reset(seed=0)
    once, every = CameraRenderer(env.model, "corner4", 48), CameraRenderer(env.model, "corner4", 48)
    assert once._static_view, "corner4 is mounted on the world: its view should be set once"
    every._static_view = False
    rng = np.random.default_rng(0)
    for _ in range(30):
        env.step(np.clip(env.expert_action() + rng.normal(0, 0.3, 4), -1, 1))
        np.testing.assert_array_equal(once.render(env.data), every.render(env.data))
    assert not CameraRenderer(env.model, "behindGripper", 48)._static_view, "a camera on the hand moves"
