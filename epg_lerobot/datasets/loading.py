"""Opening epg-record datasets for training and for EPG's demo term, and checking them against a policy."""

from dataclasses import dataclass
from pathlib import Path

import torch

from epg_lerobot.datasets.record import DatasetError, check_dataset_renderer
from epg_lerobot.policies.epg_gaussian.configuration_epg_gaussian import EPGGaussianConfig, PolicyFeatureError
from epg_lerobot.policies.loading import LoadedPolicy
from epg_lerobot.progress import progress_bar


@dataclass
class DatasetArgs:
    repo_id: str = "epg-lerobot/door_demo"  # the dataset's LeRobot repo id
    root: str = "datasets/door_demo"  # the dataset's folder


def open_dataset(repo_id: str, root: str | Path):
    """The dataset, after checking it exists, is a LeRobotDataset, and was rendered with our look."""
    root = Path(root)
    if not (root / "meta" / "info.json").exists():
        raise DatasetError(f"no LeRobotDataset at {root} (missing meta/info.json); record one with `epg-record --root {root}`")
    check_dataset_renderer(root, required=False)
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(repo_id, root=root, video_backend="pyav")  # torchcodec does not load here


def check_policy_matches_dataset(config: EPGGaussianConfig, dataset_features: dict) -> None:
    """A policy loaded with --policy.path must consume exactly the dataset's feature shapes."""
    from lerobot.utils.feature_utils import dataset_to_policy_features

    data = dataset_to_policy_features(dataset_features)
    for key, feature in {**config.input_features, **config.output_features}.items():
        if key not in data:
            raise PolicyFeatureError(f"the policy needs '{key}' but the dataset has only {sorted(data)}")
        if tuple(data[key].shape) != tuple(feature.shape):
            raise PolicyFeatureError(f"'{key}': the policy expects shape {tuple(feature.shape)}, the dataset has {tuple(data[key].shape)}")


def load_all_frames(dataset, loaded: LoadedPolicy) -> dict[str, torch.Tensor]:
    """The whole (small) dataset as normalised tensors in memory: BC then costs only forward passes."""
    keys = [*loaded.policy.config.input_features, "action"]
    items = [dataset[i] for i in progress_bar(range(len(dataset)), desc="loading frames", unit="fr", leave=False)]
    normalised = loaded.preprocessor({k: torch.stack([item[k] for item in items]) for k in keys})
    return {k: normalised[k] for k in keys}
