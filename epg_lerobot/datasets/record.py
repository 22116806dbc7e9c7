"""Recording scripted demonstrations (the door's, any task's) into a LeRobotDataset (v3), with the paper's noise
augmentation.

Each demo (the scripted expert, closed loop, on demo seeds `seed`, `seed + 1`, ...) is followed by `augment`
copies that keep its images and states and add N(0, noise_std^2) noise to its actions (clipped to [-1, 1]).
A demo that fails stops the recording, or with `--skip_failed_demos` is left out and the next seed demonstrates
instead. Every episode is reproducible from its (demo seed, copy), which the sidecar lists, so a resumed
recording regenerates exactly the episodes that an interrupted one did not save.
"""

import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from epg_lerobot.envs.image_env import ACTION_NAMES, STATE_NAMES, SawyerImageEnv
from epg_lerobot.envs.renderer_id import RENDERER_ID
from epg_lerobot.envs.task_scenario import Scenario
from epg_lerobot.errors import DatasetError
from epg_lerobot.sidecar import SIDECAR

Act = Callable[[dict[str, np.ndarray]], np.ndarray]  # one observation (no batch axis) -> one action
Teacher = Callable[[SawyerImageEnv, dict], Act]  # (the env, its reset info) -> who acts in that one episode


def expert_teacher(env: SawyerImageEnv, info: dict) -> Act:
    """Meta-World's scripted expert: it reads the true object poses from the env."""
    return lambda obs: env.expert_action()


@dataclass(frozen=True)
class EpisodeSpec:
    index: int
    demo_seed: int
    augmentation: int  # 0 = the demo itself, k > 0 = its k-th noisy copy

    @property
    def kind(self) -> str:
        return "demo" if self.augmentation == 0 else "augmented"


def next_episode(recorded: list[EpisodeSpec], augment: int, seed: int, skipped: list[int]) -> EpisodeSpec:
    """The episode after `recorded`: the last demo's next copy, or the demo of the next demo seed that was
    not skipped (the first is `seed`)."""
    if recorded and recorded[-1].augmentation < augment:
        last = recorded[-1]
        return EpisodeSpec(last.index + 1, last.demo_seed, last.augmentation + 1)
    demo_seed = recorded[-1].demo_seed + 1 if recorded else seed
    while demo_seed in skipped:
        demo_seed += 1
    return EpisodeSpec(len(recorded), demo_seed, 0)


def dataset_features(image_size: int, video: bool) -> dict:
    return {
        "observation.image": {
            "dtype": "video" if video else "image",
            "shape": (image_size, image_size, 3),
            "names": ["height", "width", "channels"],
        },
        "observation.state": {"dtype": "float32", "shape": (4,), "names": STATE_NAMES},
        "action": {"dtype": "float32", "shape": (4,), "names": ACTION_NAMES},
        "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
        "next.success": {"dtype": "bool", "shape": (1,), "names": None},
        "next.done": {"dtype": "bool", "shape": (1,), "names": None},
        "augmented": {"dtype": "bool", "shape": (1,), "names": None},
    }


def record_demo_episode(env: SawyerImageEnv, seed: int, teacher: Teacher = expert_teacher) -> list[dict]:
    """Run the demonstrator closed-loop; one frame per step: what was seen, what was done, what followed."""
    obs, info = env.reset(seed=seed)
    act, frames = teacher(env, info), []
    for _ in range(env.scenario.horizon):
        action = act(obs)
        next_obs, reward, terminated, truncated, info = env.step(action)
        frames.append(
            {
                "observation.image": obs["pixels"],
                "observation.state": obs["agent_pos"],
                "action": action,
                "next.reward": np.array([reward], np.float32),
                "next.success": np.array([info["is_success"]]),
                "next.done": np.array([terminated or truncated]),
                "augmented": np.array([False]),
            }
        )
        obs = next_obs
        if terminated or truncated:
            break
    return frames


def augment_episode(frames: list[dict], noise_std: float, rng: np.random.Generator) -> list[dict]:
    """Same images and states, actions + N(0, noise_std^2) clipped to the action box (paper section 5.2)."""
    noisy = []
    for frame in frames:
        action = np.clip(frame["action"] + rng.normal(0.0, noise_std, 4), -1.0, 1.0).astype(np.float32)
        noisy.append({**frame, "action": action, "augmented": np.array([True])})
    return noisy


def prepare_root(root: Path, overwrite: bool, resume: bool) -> bool:
    """Return True if an existing dataset is to be resumed. Never deletes anything that is not a dataset."""
    if not root.exists():
        if resume:
            raise DatasetError(f"--resume given but there is no dataset at {root}")
        return False
    if not root.is_dir():
        raise DatasetError(f"--root {root} is a file, not a folder: pass a folder for the dataset")
    if resume:
        if not (root / "meta" / "info.json").exists():
            raise DatasetError(f"--resume given but {root} holds no LeRobotDataset (no meta/info.json)")
        return True
    if not overwrite:
        raise FileExistsError(f"{root} already exists; pass --overwrite to replace it or --resume to continue it")
    if any(root.iterdir()) and not (root / "meta" / "info.json").exists():
        raise DatasetError(f"refusing to --overwrite {root}: it is not empty and is not a LeRobotDataset")
    shutil.rmtree(root)
    return False


def recorded_episodes(sidecar: dict) -> list[EpisodeSpec]:
    return [EpisodeSpec(e["episode_index"], e["demo_seed"], e["augmentation"]) for e in sidecar["episodes"]]


def write_sidecar(
    root: Path, scenario: Scenario, recorded: list[EpisodeSpec], skipped: list[int], noise_std: float, moved_demo: str | None
) -> None:
    sidecar = {
        "renderer": RENDERER_ID,
        "scenario": scenario.to_dict(),
        "noise_std": noise_std,
        "moved_demo": moved_demo,
        "episodes": [
            {"episode_index": e.index, "kind": e.kind, "demo_seed": e.demo_seed, "augmentation": e.augmentation} for e in recorded
        ],
        "skipped_demo_seeds": skipped,  # demos that did not open their door (--skip_failed_demos)
    }
    path = root / SIDECAR
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(sidecar, indent=2))
