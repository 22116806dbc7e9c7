"""What the door env and every Meta-World task env share: a Meta-World env seen through one camera at 48x48,
LeRobot-style observations, success ends the episode, the scenario's horizon truncates it.

Observations are {"pixels": uint8 HxWx3 from the policy camera, "agent_pos": float32[4] hand xyz + gripper},
the info dict carries "is_success" (LeRobot's key). Everything random comes from the seed given to reset().
"""

import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
from gymnasium import spaces  # noqa: E402

from epg_lerobot.envs.render import CameraRenderer  # noqa: E402

STATE_NAMES = ["hand_x", "hand_y", "hand_z", "gripper"]
ACTION_NAMES = ["delta_x", "delta_y", "delta_z", "gripper"]
PROGRESS_STEP = 2**-12  # the progress reward's unit: a float32 holds any sum of up to 2**12 of them exactly


class SawyerImageEnv(gym.Env):
    """A subclass builds `self._mw` (the Meta-World env, max_path_length lifted: our horizon truncates) and
    `self._expert` (its scripted policy), then calls `_setup`; it resets its scene in `reset`."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 80}

    def _setup(self, scenario, render: bool, task_description: str) -> None:
        """render=False skips the camera (pixels stay black): physics-only replays, e.g. for run logs."""
        self.scenario = scenario
        self.render_mode = "rgb_array"
        self._mw.max_path_length = 10**9
        self._camera = CameraRenderer(self._mw.model, scenario.camera, scenario.image_size)
        size = scenario.image_size
        self._render = render
        self._black = np.zeros((size, size, 3), np.uint8)
        self.observation_space = spaces.Dict(
            {
                "pixels": spaces.Box(0, 255, (size, size, 3), np.uint8),
                "agent_pos": spaces.Box(-np.inf, np.inf, (4,), np.float32),
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.task_description = task_description
        self.task = task_description
        self._mw_obs: np.ndarray | None = None
        self._next_scenario = None
        self._steps = 0
        self._pixels: np.ndarray | None = None

    @property
    def _max_episode_steps(self) -> int:
        """What LeRobot's eval loop reads for the episode length."""
        return self.scenario.horizon

    @property
    def next_scenario(self):
        return self._next_scenario or self.scenario

    @next_scenario.setter
    def next_scenario(self, scenario) -> None:
        """Use `scenario` from the next reset on (None keeps the current one). Task and camera cannot change."""
        if scenario is None:
            return
        if scenario != self.scenario:  # an equal one was validated when it became this env's (a region's: ~14 ms)
            self._check_scenario(scenario)
            if (scenario.task, scenario.camera, scenario.image_size) != (
                self.scenario.task,
                self.scenario.camera,
                self.scenario.image_size,
            ):
                raise ValueError(f"a {type(self).__name__}'s task, camera and image size are fixed when it is built")
        self._next_scenario = scenario

    def _check_scenario(self, scenario) -> None:
        scenario.validate()

    def _take_next_scenario(self) -> None:
        if self._next_scenario is not None:
            self.scenario, self._next_scenario = self._next_scenario, None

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

    def step(self, action: np.ndarray):
        action = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)
        success, dense_reward = self._physics_step(action)
        self._steps += 1
        reward = self._reward(success, dense_reward)
        truncated = self._steps >= self.scenario.horizon and not success
        return self._observation(), reward, success, truncated, {"is_success": success}

    def _physics_step(self, action: np.ndarray) -> tuple[bool, float]:
        """Meta-World's step: sets `_mw_obs`, returns its success and shaped reward."""
        self._mw_obs, dense_reward, _, _, mw_info = self._mw.step(action)
        return bool(mw_info["success"]), float(dense_reward)

    def _reward(self, success: bool, dense_reward: float) -> float:
        if self.scenario.reward == "progress":
            return self._progress_reward(success, self._progress(dense_reward))
        return float(success) if self.scenario.reward == "sparse" else dense_reward

    def _progress(self, dense_reward: float) -> float:
        """How far the episode has got towards success, in [0, 1] (the door's own measure, a task's shaping)."""
        raise NotImplementedError

    def _progress_reward(self, success: bool, progress: float) -> float:
        """The progress reward: an episode's return is 1 on success, else half the best progress it reached,
        paid as it rises. Bounded like the sparse one (EPG's racing needs that), but where no individual
        succeeds, the ones that get closer still rank higher. Paid in whole PROGRESS_STEPs, so float32 sums
        are exact and two successes tie at 1. (reset sets _best_progress to 0.)"""
        reached = math.floor(progress / 2 / PROGRESS_STEP) * PROGRESS_STEP
        best = 1.0 if success else max(self._best_progress, reached)
        reward, self._best_progress = best - self._best_progress, best
        return reward

    def _observation(self) -> dict:
        self._pixels = self._camera.render(self._mw.data) if self._render else self._black
        return {"pixels": self._pixels, "agent_pos": self._mw_obs[:4].astype(np.float32)}

    def render(self) -> np.ndarray:
        return self._pixels

    def expert_action(self) -> np.ndarray:
        """Meta-World's scripted expert on the current state (it edits its input, hence the copy)."""
        return np.clip(self._expert.get_action(self._mw_obs.copy()), -1.0, 1.0).astype(np.float32)

    def close(self) -> None:
        self._camera.close()
        self._mw.close()
