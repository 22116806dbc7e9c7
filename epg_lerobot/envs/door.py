"""Meta-World door-open-v3 in a chosen `DoorScenario`, as a Gymnasium env with LeRobot-style observations
(`SawyerImageEnv`). The door, its handle and the hand's start are placed by hand; everything random (jitter
of door and hand) comes from the seed given to reset().
"""

import warnings

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation
from scipy.spatial.transform._rotation_cy import _from_matrix_orthogonal

from epg_lerobot.envs.image_env import ACTION_NAMES, STATE_NAMES, SawyerImageEnv
from epg_lerobot.envs.metaworld_tasks import lean_reset
from epg_lerobot.envs.scenario import NOMINAL_HAND_POS, SUCCESS_TOLERANCE, DoorScenario

__all__ = ["ACTION_NAMES", "STATE_NAMES", "TASK_DESCRIPTION", "DoorEnv"]

TASK_DESCRIPTION = "open the door"
HANDLE_GEOM_MIN_X = 0.3  # geoms of door_link further than this from the hinge make up the handle
MOCAP_QUAT = np.array([1.0, 0.0, 1.0, 0.0])  # Meta-World holds the hand's orientation
GRIPPER_SPAN = 0.1  # m between the claws that Meta-World's observation calls fully open
ORTHOGONAL = 1e-12 + 1e-5 * np.eye(3)  # scipy's from_matrix test of M M^T against I (isclose, atol 1e-12)
# The scripted expert's gain saturates its actions on purpose; its warning about that is noise.
warnings.filterwarnings("ignore", message=r"Constant\(s\) may be too high")


def matrix_quat(matrix: np.ndarray) -> np.ndarray:
    """scipy's `Rotation.from_matrix(matrix).as_quat()`, what Meta-World observes, bit for bit; ~25x faster on a
    rotation matrix as MuJoCo computes it (orthogonal, so scipy skips its orthogonalising SVD) by calling the
    conversion scipy runs then, without the Python around it. Anything else goes to scipy itself."""
    if np.linalg.det(matrix) > 0 and (np.abs(matrix @ matrix.T - np.eye(3)) <= ORTHOGONAL).all():
        return _from_matrix_orthogonal(matrix)
    return Rotation.from_matrix(matrix).as_quat()


class DoorEnv(SawyerImageEnv):
    def __init__(self, scenario: DoorScenario | None = None, render: bool = True) -> None:
        """render=False skips the camera (pixels stay black): physics-only replays, e.g. for run logs."""
        from metaworld.envs import SawyerDoorEnvV3
        from metaworld.policies import SawyerDoorOpenV3Policy

        scenario = (scenario or DoorScenario()).validate()
        self._mw = SawyerDoorEnvV3()
        self._mw._set_task_called = True  # we place the door ourselves, no Meta-World Task object needed
        self._mw._freeze_rand_vec = True
        self._mw._last_rand_vec = scenario.door_pos.copy()
        self._expert = SawyerDoorOpenV3Policy()
        self._handle_geoms, self._handle_geom_pos = self._find_handle_geoms()
        model = self._mw.model
        self._hand, self._claws = model.body("hand").id, [model.body(name).id for name in ("rightclaw", "leftclaw")]
        self._handle = model.geom("handle").id
        self._obs_low, self._obs_high = self._mw.sawyer_observation_space.low, self._mw.sawyer_observation_space.high
        self._setup(scenario, render, TASK_DESCRIPTION)

    def _find_handle_geoms(self) -> tuple[np.ndarray, np.ndarray]:
        model = self._mw.model
        door_link = model.body("door_link").id
        ids = np.array([g for g in range(model.ngeom) if model.geom_bodyid[g] == door_link and model.geom_pos[g, 0] > HANDLE_GEOM_MIN_X])
        return ids, model.geom_pos[ids].copy()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._take_next_scenario()
        jitter = self.scenario.jitter
        door_pos = self.scenario.episode_door_pos(seed, self.np_random)
        self._mw._last_rand_vec = door_pos
        self._mw.hand_init_pos = np.asarray(NOMINAL_HAND_POS) + self.np_random.uniform(-jitter, jitter, 3)
        self._mw.model.geom_pos[self._handle_geoms] = self._handle_geom_pos + np.asarray(self.scenario.handle_offset)
        self._mw_obs, _ = lean_reset(self._mw)
        if self.scenario.door_angle != 0.0:
            self._mw._set_obj_xyz(np.array(self.scenario.door_angle))
            self._mw_obs = self._mw._get_obs()
        self._steps = 0
        self._progress_start = self._mw_obs[:7].copy()  # hand and handle where the episode starts
        self._best_progress = 0.0
        return self._observation(), {"is_success": False, "door_pos": door_pos.copy(), "object_pos": door_pos.copy()}

    def _physics_step(self, action: np.ndarray) -> tuple[bool, float]:
        """Meta-World's door step without the Python around its physics (issue #33): the same mocap and gripper
        control and mj_step calls, its observation and success read straight from mjData, its shaped reward
        (~4 % of a step) only where reward="dense" asks for it. Bitwise Meta-World's (tests/test_door_env.py)."""
        mw, model, data = self._mw, self._mw.model, self._mw.data
        mocap = data.mocap_pos + (action[:3] * mw.action_scale)[None]
        mocap[0] = np.clip(mocap[0], mw.mocap_low, mw.mocap_high)
        data.mocap_pos, data.mocap_quat = mocap, MOCAP_QUAT
        data.ctrl[:] = (action[3], -action[3])
        mujoco.mj_step(model, data, nstep=mw.frame_skip)
        mujoco.mj_rnePostConstraint(model, data)
        mw.curr_path_length += 1
        mujoco.mj_forward(model, data)
        self._mw_obs = self._observe()
        success = bool(abs(self._mw_obs[4] - mw._target_pos[0]) <= SUCCESS_TOLERANCE)
        dense_reward = float(mw.evaluate_state(self._mw_obs, action)[0]) if self.scenario.reward == "dense" else 0.0
        return success, dense_reward

    def _observe(self) -> np.ndarray:
        """Meta-World's 39-number observation (`_get_obs`, clipped as its step clips it): hand, gripper opening,
        handle position and quaternion, the previous step's 18 of them, the goal (zeros: partially observable)."""
        mw, data = self._mw, self._mw.data
        current = np.zeros(18)
        current[:3] = data.xpos[self._hand]
        current[3] = np.clip(np.linalg.norm(data.xpos[self._claws[0]] - data.xpos[self._claws[1]]) / GRIPPER_SPAN, 0.0, 1.0)
        current[4:7] = data.geom_xpos[self._handle]
        current[7:11] = matrix_quat(data.geom_xmat[self._handle].reshape(3, 3))
        goal = np.zeros(3) if mw._partially_observable else mw._target_pos
        observation = np.hstack((current, mw._prev_obs, goal))
        mw._prev_obs = current
        return np.clip(observation, self._obs_low, self._obs_high)

    def progress(self) -> float:
        """How far the episode has got towards opening the door, in [0, 1]: half for the hand's way to the handle
        (from where both started), half for the handle's way towards the success line (Meta-World's: the
        handle within 0.08 m of the goal in x)."""
        hand0, handle0 = self._progress_start[:3], self._progress_start[4:7]
        hand, handle = self._mw_obs[:3], self._mw_obs[4:7]
        reach = 1.0 - np.linalg.norm(hand - handle) / max(np.linalg.norm(hand0 - handle0), 1e-6)
        swing = (handle0[0] - handle[0]) / max(handle0[0] - self._mw._target_pos[0] - SUCCESS_TOLERANCE, 1e-6)
        return float(np.clip(reach, 0.0, 1.0) + np.clip(swing, 0.0, 1.0)) / 2

    def _progress(self, dense_reward: float) -> float:
        return self.progress()
