"""The one recorded demo moved with the door (or a task's object): the demonstrator for scenes the demo never saw.

Door and handle move rigidly with the door's position, so the demo's hand path, shifted by where an episode's
door stands against the demo's, opens that door too, wherever the hand reaches it (a task's object: where it
moves rigidly and its goal does not matter, experiments/task_moved_demo.py measures which). `epg-record --moved_demo`
records such episodes into a new dataset (more demonstrations from the one, as MimicGen and DemoGen
generate them); `demo_teacher` labels with it. Either way the door's position comes from
the trainer, which drew it; the policy trained on the result never gets it.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from epg_lerobot.datasets.record import Act, DatasetError, Teacher
from epg_lerobot.envs.image_env import SawyerImageEnv
from epg_lerobot.envs.task_scenario import scenario_from_dict
from epg_lerobot.envs.vector import object_pos_of
from epg_lerobot.sidecar import read_sidecar


@dataclass(frozen=True)
class DemoPath:
    """One recorded demo: the hand's path, the gripper commands along it, and where its door (object) stood."""

    hand: np.ndarray  # (T, 3) m
    gripper: np.ndarray  # (T,)
    object_pos: np.ndarray  # (3,) m


def load_demo_path(root: str | Path, repo_id: str = "epg-lerobot/door_demo") -> DemoPath:
    """The first demo episode of an epg-record dataset (not a noise-augmented copy), and its door's (object's)
    position, which the recording's scenario and the demo's seed reproduce exactly."""
    from epg_lerobot.datasets.loading import open_dataset

    dataset = open_dataset(repo_id, root)  # names what is missing where there is no dataset
    sidecar = read_sidecar(Path(root))
    demos = [e for e in sidecar.get("episodes", []) if e["kind"] == "demo"]
    if not demos:
        raise DatasetError(f"{root} holds no recorded demo episode (its {root}/meta sidecar lists none)")
    columns = dataset.hf_dataset.select_columns(["episode_index", "observation.state", "action"]).with_format("numpy")
    mine = np.asarray(columns["episode_index"]) == demos[0]["episode_index"]
    states, actions = np.asarray(columns["observation.state"])[mine], np.asarray(columns["action"])[mine]
    object_pos = object_pos_of(scenario_from_dict(sidecar["scenario"]), demos[0]["demo_seed"])
    return DemoPath(states[:, :3].astype(np.float64), actions[:, 3].copy(), object_pos)


class DemoFollower:
    """The demo moved with the door: its hand path shifted by where this episode's door stands against the
    demo's, followed waypoint by waypoint (the next one once the hand is within `advance` m; the action
    `gain` x the way to it, clipped; the demo's gripper there). Door and handle move rigidly with the door's
    position, so the demo's way of opening it holds anywhere the hand reaches. It needs the door's position,
    which the trainer knows (it drew it); the student never gets it. Stateful: one follower per episode,
    called on the hand positions in order. Followed in time instead of by waypoints, the shifted path runs
    out of horizon where the door is far (measured over the workspace's 22 cells, 10 doors each: 220/220
    opened with gain 100 and 4 cm, 73% with gain 50 and 2 cm)."""

    def __init__(self, demo: DemoPath, object_pos: np.ndarray, gain: float = 100.0, advance: float = 0.04) -> None:
        self.path, self.gripper = demo.hand + (np.asarray(object_pos) - demo.object_pos), demo.gripper
        self.gain, self.advance, self.waypoint = gain, advance, 0

    def __call__(self, hand: np.ndarray) -> np.ndarray:
        while self.waypoint < len(self.path) - 1 and np.linalg.norm(self.path[self.waypoint] - hand) < self.advance:
            self.waypoint += 1
        step = np.clip(self.gain * (self.path[self.waypoint] - hand), -1.0, 1.0)
        return np.append(step, self.gripper[self.waypoint]).astype(np.float32)


def demo_teacher(demo: DemoPath) -> Teacher:
    """`DemoFollower` as a teacher: a fresh follower for each episode's door (object)."""

    def teacher(env: SawyerImageEnv, info: dict) -> Act:
        follow = DemoFollower(demo, info["object_pos"])
        return lambda obs: follow(obs["agent_pos"][:3])

    return teacher
