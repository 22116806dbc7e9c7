"""Any Meta-World v3 task but the door in a `TaskScenario`, as the door env is (`SawyerImageEnv`): the task built
as LeRobot builds it (`make_task_env`), its objects placed through Meta-World's own reset vector (`reset_placed`),
so its scripted expert keeps working. A reset with seed s puts the object at the scenario's offset from nominal
(or a draw from its region by s), jitters its x and y and the hand's start by +-jitter, all from s.
"""

import numpy as np

from epg_lerobot.envs.image_env import SawyerImageEnv
from epg_lerobot.envs.metaworld_tasks import SceneRejected, make_task_env, nominal, placed, reset_placed, scripted_policy
from epg_lerobot.envs.task_scenario import TaskScenario

JITTER_DRAWS = 10  # draws of a scene's jitter before a scene its task's reset keeps rejecting is refused


def task_description(task: str) -> str:
    """LeRobot's description of a Meta-World task (what its datasets and policies are told)."""
    from lerobot.envs.metaworld import TASK_DESCRIPTIONS

    return TASK_DESCRIPTIONS[task]


class TaskEnv(SawyerImageEnv):
    def __init__(self, scenario: TaskScenario, render: bool = True) -> None:
        """render=False skips the camera (pixels stay black): physics-only replays and workspace sweeps."""
        scenario.validate(workspace=False)  # the measured limits: pools and CLIs check them, a sweep measures them
        self._mw = make_task_env(scenario.task)
        self._expert = scripted_policy(scenario.task)
        self._hand_start = np.array(self._mw.hand_init_pos, np.float64)
        nominal(self._mw)  # found now (it costs a reset), not in the first episode
        self._setup(scenario, render, task_description(scenario.task))

    def _check_scenario(self, scenario: TaskScenario) -> None:
        scenario.validate(workspace=False)

    def scene_vector(self, seed: int, draw: int = 0) -> np.ndarray:
        """Meta-World's reset vector of the episode with `seed`: the object at its offset and jitter (its
        `draw`-th draw), the goal (where the task has one) moved by goal_offset."""
        jitter_seed = seed if draw == 0 else [seed, draw]
        vector = placed(self._mw, self.scenario.episode_offset(seed), self.scenario.jitter, jitter_seed)
        if len(vector) >= 6:
            vector[3:6] += np.asarray(self.scenario.goal_offset)
        return vector

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._take_next_scenario()
        if seed is None:  # LeRobot's autoreset: the next seed from the env's own generator
            seed = int(self.np_random.integers(2**31))
        jitter = self.scenario.jitter
        self._mw.hand_init_pos = self._hand_start + self.np_random.uniform(-jitter, jitter, 3)
        vector = self._reset_scene(seed)
        self._place_target_sites()
        self._steps, self._best_progress = 0, 0.0
        return self._observation(), {"is_success": False, "object_pos": vector[:3].copy()}

    def _reset_scene(self, seed: int) -> np.ndarray:
        """Reset Meta-World into the episode's scene and return its vector. Where the task's reset rejects the
        jittered scene (e.g. box-close keeps its box 0.25 m from the goal), the jitter is drawn again from the
        seed, as Meta-World resamples its own scenes; only a scene rejected on every draw is refused."""
        for draw in range(JITTER_DRAWS):
            vector = self.scene_vector(seed, draw)
            try:
                self._mw_obs, _ = reset_placed(self._mw, vector, seed)
                return vector
            except SceneRejected as err:
                rejected = err
        offset = self.scenario.episode_offset(seed).round(3).tolist()
        raise SceneRejected(
            f"{self.scenario.task} rejects the scene of seed {seed} (offset {offset}) on {JITTER_DRAWS} jitter draws: {rejected}"
        ) from rejected

    def _place_target_sites(self) -> None:
        """Draw the goal where Meta-World's step draws it. Its step writes each target site's position into
        mjData after the physics, but its reset sets the site in the model only, so the reset frame showed the
        goal where the env's previous episode left it: an episode then depended on which episodes its worker
        had run before (push-v3: one pixel of the first frame, enough to change a run on 2 workers)."""
        for name, position in self._mw._target_site_config:
            self._mw._set_pos_site(name, position)

    def _progress(self, dense_reward: float) -> float:
        """Meta-World's shaped reward of the step (0 to 10, 10 at the goal) as progress."""
        return float(np.clip(dense_reward / 10.0, 0.0, 1.0))
