"""Meta-World door-open-v3 in a chosen `DoorScenario`, as a Gymnasium env with LeRobot-style observations
(`SawyerImageEnv`). The door, its handle and the hand's start are placed by hand; everything random (jitter
of door and hand) comes from the seed given to reset().
"""

import warnings

import numpy as np

from epg_lerobot.envs.image_env import ACTION_NAMES, STATE_NAMES, SawyerImageEnv
from epg_lerobot.envs.scenario import NOMINAL_HAND_POS, SUCCESS_TOLERANCE, DoorScenario

__all__ = ["ACTION_NAMES", "STATE_NAMES", "TASK_DESCRIPTION", "DoorEnv"]

TASK_DESCRIPTION = "open the door"
HANDLE_GEOM_MIN_X = 0.3  # geoms of door_link further than this from the hinge make up the handle
# The scripted expert's gain saturates its actions on purpose; its warning about that is noise.
warnings.filterwarnings("ignore", message=r"Constant\(s\) may be too high")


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
        self._mw_obs, _ = self._mw.reset()
        if self.scenario.door_angle != 0.0:
            self._mw._set_obj_xyz(np.array(self.scenario.door_angle))
            self._mw_obs = self._mw._get_obs()
        self._steps = 0
        self._progress_start = self._mw_obs[:7].copy()  # hand and handle where the episode starts
        self._best_progress = 0.0
        return self._observation(), {"is_success": False, "door_pos": door_pos.copy(), "object_pos": door_pos.copy()}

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
