"""Meta-World door-open-v3 in a chosen `DoorScenario`, as a Gymnasium env with LeRobot-style observations.

Observations are {"pixels": uint8 HxWx3 from the policy camera, "agent_pos": float32[4] hand xyz + gripper},
the info dict carries "is_success" (LeRobot's key). The episode terminates on success and is truncated at
the scenario's horizon. Everything random (jitter of door and hand) comes from the seed given to reset().
"""

import os
import warnings

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
from gymnasium import spaces  # noqa: E402

from epg_lerobot.envs.render import CameraRenderer  # noqa: E402
from epg_lerobot.envs.scenario import NOMINAL_HAND_POS, SUCCESS_TOLERANCE, DoorScenario  # noqa: E402

TASK_DESCRIPTION = "open the door"
STATE_NAMES = ["hand_x", "hand_y", "hand_z", "gripper"]
ACTION_NAMES = ["delta_x", "delta_y", "delta_z", "gripper"]
HANDLE_GEOM_MIN_X = 0.3
# The scripted expert's gain saturates its actions on purpose; its warning about that is noise.
warnings.filterwarnings(
    "ignore", message=r"Constant\(s\) may be too high"
)  # geoms of door_link further than this from the hinge make up the handle


class DoorEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 80}

    def __init__(self, scenario: DoorScenario | None = None, render: bool = True) -> None:
        """render=False skips the camera (pixels stay black): physics-only replays, e.g. for run logs."""
        from metaworld.envs import SawyerDoorEnvV3
        from metaworld.policies import SawyerDoorOpenV3Policy

        self.scenario = (scenario or DoorScenario()).validate()
        self.render_mode = "rgb_array"
        self._mw = SawyerDoorEnvV3()
        self._mw._set_task_called = True  # we place the door ourselves, no Meta-World Task object needed
        self._mw._freeze_rand_vec = True
        self._mw._last_rand_vec = self.scenario.door_pos.copy()
        self._mw.max_path_length = 10**9  # our horizon truncates; Meta-World would raise past its own
        self._expert = SawyerDoorOpenV3Policy()
        self._handle_geoms, self._handle_geom_pos = self._find_handle_geoms()
        self._camera = CameraRenderer(self._mw.model, self.scenario.camera, self.scenario.image_size)
        size = self.scenario.image_size
        self._render = render
        self._black = np.zeros((size, size, 3), np.uint8)
        self.observation_space = spaces.Dict(
            {
                "pixels": spaces.Box(0, 255, (size, size, 3), np.uint8),
                "agent_pos": spaces.Box(-np.inf, np.inf, (4,), np.float32),
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.task_description = TASK_DESCRIPTION
        self.task = TASK_DESCRIPTION
        self._mw_obs: np.ndarray | None = None
        self._next_scenario: DoorScenario | None = None
        self._steps = 0
        self._pixels: np.ndarray | None = None

    @property
    def _max_episode_steps(self) -> int:
        """What LeRobot's eval loop reads for the episode length."""
        return self.scenario.horizon

    @property
    def next_scenario(self) -> DoorScenario:
        return self._next_scenario or self.scenario

    @next_scenario.setter
    def next_scenario(self, scenario: DoorScenario | None) -> None:
        """Use `scenario` from the next reset on (None keeps the current one). The camera cannot change."""
        if scenario is None:
            return
        if scenario != self.scenario:  # an equal one was validated when it became this env's (a region's: ~14 ms)
            scenario.validate()
            if (scenario.camera, scenario.image_size) != (self.scenario.camera, self.scenario.image_size):
                raise ValueError("a DoorEnv's camera and image size are fixed when it is built")
        self._next_scenario = scenario

    @property
    def model(self):
        """The physics MjModel (full meshes)."""
        return self._mw.model

    @property
    def data(self):
        return self._mw.data

    @property
    def fps(self) -> int:
        return round(1.0 / self._mw.dt)

    def _find_handle_geoms(self) -> tuple[np.ndarray, np.ndarray]:
        model = self._mw.model
        door_link = model.body("door_link").id
        ids = np.array([g for g in range(model.ngeom) if model.geom_bodyid[g] == door_link and model.geom_pos[g, 0] > HANDLE_GEOM_MIN_X])
        return ids, model.geom_pos[ids].copy()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if self._next_scenario is not None:
            self.scenario, self._next_scenario = self._next_scenario, None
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
        return self._observation(), {"is_success": False, "door_pos": door_pos.copy()}

    def step(self, action: np.ndarray):
        action = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)
        self._mw_obs, dense_reward, _, _, mw_info = self._mw.step(action)
        self._steps += 1
        success = bool(mw_info["success"])
        if self.scenario.reward == "progress":
            reward = self._progress_reward(success)
        else:
            reward = float(success) if self.scenario.reward == "sparse" else float(dense_reward)
        truncated = self._steps >= self.scenario.horizon and not success
        return self._observation(), reward, success, truncated, {"is_success": success}

    def progress(self) -> float:
        """How far the episode has got towards opening the door, in [0, 1]: half for the hand's way to the handle
        (from where both started), half for the handle's way towards the success line (Meta-World's: the
        handle within 0.08 m of the goal in x)."""
        hand0, handle0 = self._progress_start[:3], self._progress_start[4:7]
        hand, handle = self._mw_obs[:3], self._mw_obs[4:7]
        reach = 1.0 - np.linalg.norm(hand - handle) / max(np.linalg.norm(hand0 - handle0), 1e-6)
        swing = (handle0[0] - handle[0]) / max(handle0[0] - self._mw._target_pos[0] - SUCCESS_TOLERANCE, 1e-6)
        return float(np.clip(reach, 0.0, 1.0) + np.clip(swing, 0.0, 1.0)) / 2

    def _progress_reward(self, success: bool) -> float:
        """The progress reward: an episode's return is 1 on success, else half the best progress it reached,
        paid as it rises. Bounded like the sparse one (EPG's racing needs that), but where no individual opens
        the door, the ones that get closer still rank higher."""
        best = 1.0 if success else max(self._best_progress, self.progress() / 2)
        reward, self._best_progress = best - self._best_progress, best
        return reward

    def _observation(self) -> dict:
        self._pixels = self._camera.render(self._mw.data) if self._render else self._black
        return {"pixels": self._pixels, "agent_pos": self._mw_obs[:4].astype(np.float32)}

    def render(self) -> np.ndarray:
        return self._pixels

    def expert_action(self) -> np.ndarray:
        """Meta-World's scripted door expert on the current state (it edits its input, hence the copy)."""
        return np.clip(self._expert.get_action(self._mw_obs.copy()), -1.0, 1.0).astype(np.float32)

    def close(self) -> None:
        self._camera.close()
        self._mw.close()
