"""Opening epg-record datasets for training and for EPG's demo term, and checking them against a policy."""

from pathlib import Path

import numpy as np
import torch

from epg_lerobot.datasets.record import DatasetError, dataset_features
from epg_lerobot.policies.epg_gaussian.configuration_epg_gaussian import EPGGaussianConfig, PolicyFeatureError
from epg_lerobot.policies.loading import LoadedPolicy
from epg_lerobot.progress import progress_bar
from epg_lerobot.sidecar import check_dataset_renderer

IMAGE_KEY, STATE_KEY, ACTION_KEY = "observation.image", "observation.state", "action"


def open_dataset(repo_id: str, root: str | Path):
    """The dataset, after checking it exists, is a LeRobotDataset, and was rendered with our look."""
    root = Path(root)
    if not (root / "meta" / "info.json").exists():
        raise DatasetError(f"no LeRobotDataset at {root} (missing meta/info.json); record one with `epg-record --root {root}`")
    check_dataset_renderer(root, required=False)
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset(repo_id, root=root, video_backend="pyav")  # torchcodec does not load here
    check_door_features(root, dataset.meta.features)
    check_finite_frames(root, dataset)
    return dataset


def check_door_features(root: Path, features: dict) -> None:
    """The dataset's action, state and image have the shapes the door env takes and gives (as epg-record
    writes them), so a policy trained on it can act there: checked before any training, not at eval."""
    image = features.get(IMAGE_KEY, {}).get("shape")
    expected = dataset_features(image[0] if image else 48, video=False)
    for key in (IMAGE_KEY, STATE_KEY, ACTION_KEY):
        found = features.get(key, {}).get("shape")
        if found is None or tuple(found) != tuple(expected[key]["shape"]):
            raise DatasetError(
                f"{root}: feature '{key}' has shape {None if found is None else tuple(found)}, but the door env "
                f"{'takes' if key == ACTION_KEY else 'gives'} {tuple(expected[key]['shape'])} (square RGB images of any size); "
                "record a dataset for it with epg-record"
            )


def check_finite_frames(root: Path, dataset) -> None:
    """Every number in the float features is finite: a NaN action trains a NaN policy. Names the first bad frame."""
    keys = [k for k, f in dataset.meta.features.items() if f["dtype"].startswith("float")]
    columns = dataset.hf_dataset.with_format("numpy", columns=[*keys, "episode_index", "frame_index"])[:]
    for key in keys:
        values = columns[key].reshape(len(columns[key]), -1)
        bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
        if len(bad):
            row = int(bad[0])
            raise DatasetError(
                f"{root}: '{key}' is not finite ({values[row].tolist()}) in episode {int(columns['episode_index'][row])}, "
                f"frame {int(columns['frame_index'][row])} (the first of {len(bad)} such frames); fix or re-record the dataset"
            )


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
