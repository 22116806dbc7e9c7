"""Saving and loading epg_gaussian policies the LeRobot way, plus the observation -> batch path used in rollouts.

A saved policy is a LeRobot `pretrained_model` directory: config.json, model.safetensors and the pre/post
processor files (with the dataset's normalisation stats), plus `epg_lerobot.json` naming the renderer whose
images it was trained on. Weights are only ever read with safetensors.
"""

import json
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from epg_lerobot.envs.renderer_id import RENDERER_ID, check_renderer_id

POLICY_SIDECAR = "epg_lerobot.json"


class PolicyLoadError(ValueError):
    """A policy directory that is missing, incomplete, or not an epg_gaussian policy."""


OBS_IMAGE, OBS_STATE = "observation.image", "observation.state"  # LeRobot's names for what pixels and agent_pos become
Normalisation = tuple[torch.Tensor, torch.Tensor] | None  # (mean, std + eps) of a feature; None: passed as it is


@dataclass(frozen=True)
class ObservationBatcher:
    """What LeRobot's `preprocess_observation` and a policy preprocessor of its default shape (no renames, batch,
    CPU, mean/std or identity per feature) do to our envs' batched observations, as the same tensor ops without
    the pipeline's per-call Python: ~0.1 ms of every rollout step, most of a state-space one. Bitwise LeRobot's
    (tests/test_policy.py)."""

    image: Normalisation  # observation.image, from uint8 HWC pixels
    state: Normalisation  # observation.state, from agent_pos

    @classmethod
    def of(cls, preprocessor) -> "ObservationBatcher | None":
        """The batcher doing what `preprocessor` does; None where it does anything else (LeRobot's path then)."""
        from lerobot.configs.types import FeatureType, NormalizationMode
        from lerobot.processor import (
            AddBatchDimensionProcessorStep,
            DeviceProcessorStep,
            NormalizerProcessorStep,
            RenameObservationsProcessorStep,
        )

        steps = getattr(preprocessor, "steps", [])
        shape = (RenameObservationsProcessorStep, AddBatchDimensionProcessorStep, DeviceProcessorStep, NormalizerProcessorStep)
        if [type(step) for step in steps] != list(shape):
            return None
        rename, _, device, normaliser = steps
        tensor_stats = getattr(normaliser, "_tensor_stats", None)  # LeRobot's own copy of the stats as tensors
        if tensor_stats is None:
            return None
        selected = normaliser.normalize_observation_keys
        modes = {  # the observation features the normaliser transforms, and how (what its _apply_transform checks)
            k: normaliser.norm_map.get(f.type, NormalizationMode.IDENTITY)
            for k, f in normaliser.features.items()
            if f.type is not FeatureType.ACTION and k in tensor_stats and (selected is None or k in selected)
        }
        modes = {k: m for k, m in modes.items() if m is not NormalizationMode.IDENTITY}
        plain = not rename.rename_map and device.device == "cpu" and device.float_dtype is None
        if not plain or set(modes.values()) - {NormalizationMode.MEAN_STD} or set(modes) - {OBS_IMAGE, OBS_STATE}:
            return None

        def normalisation(key: str) -> Normalisation:
            return (tensor_stats[key]["mean"], tensor_stats[key]["std"] + normaliser.eps) if key in modes else None

        return cls(normalisation(OBS_IMAGE), normalisation(OBS_STATE))

    def __call__(self, observation: dict[str, np.ndarray]) -> dict[str, torch.Tensor] | None:
        """The policy batch, or None for observations other than batched pixels and agent_pos."""
        if not observation.keys() <= {"pixels", "agent_pos"} or any(np.ndim(v) < 2 for v in observation.values()):
            return None
        batch = {}
        if "pixels" in observation:
            if observation["pixels"].dtype != np.uint8:
                return None  # LeRobot's path says what is wrong
            image = torch.from_numpy(observation["pixels"]).permute(0, 3, 1, 2).contiguous().type(torch.float32)
            image /= 255
            batch[OBS_IMAGE] = _normalised(image, self.image)
        if "agent_pos" in observation:
            batch[OBS_STATE] = _normalised(torch.from_numpy(observation["agent_pos"]).float(), self.state)
        return batch


def _normalised(x: torch.Tensor, normalisation: Normalisation) -> torch.Tensor:
    return x if normalisation is None else (x - normalisation[0]) / normalisation[1]


@dataclass
class LoadedPolicy:
    policy: "torch.nn.Module"
    preprocessor: object
    postprocessor: object
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._batcher = ObservationBatcher.of(self.preprocessor)

    def batch(self, observation: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
        """Env observations (batched numpy, LeRobot keys pixels/agent_pos) -> normalised policy batch."""
        if self._batcher is not None and (batch := self._batcher(observation)) is not None:
            return batch
        from lerobot.envs.utils import preprocess_observation

        normalised = self.preprocessor(preprocess_observation(observation))
        return {k: v for k, v in normalised.items() if isinstance(v, torch.Tensor)}

    @torch.no_grad()
    def act(self, observation: dict[str, np.ndarray], deterministic: bool = True) -> np.ndarray:
        return self.policy.act(self.batch(observation), deterministic=deterministic).numpy()


def resolve_policy_dir(path: str | Path) -> Path:
    """Accept a pretrained_model dir, or a run/checkpoint dir that holds one."""
    path = Path(path)
    for candidate in (path, path / "pretrained_model"):
        if (candidate / "config.json").exists():
            return candidate
    if not path.exists():
        raise PolicyLoadError(f"policy path {path} does not exist")
    raise PolicyLoadError(f"{path} is not a LeRobot pretrained_model directory (no config.json in it or in pretrained_model/)")


def read_policy_config(directory: Path):
    """The EPGGaussianConfig in `directory`/config.json, parsed as LeRobot's PreTrainedConfig.from_pretrained
    does (draccus, JSON), without the temporary copy that it leaves behind on every call."""
    import draccus

    from epg_lerobot.policies.epg_gaussian.configuration_epg_gaussian import EPGGaussianConfig, PolicyFeatureError

    path = directory / "config.json"
    try:
        saved = json.loads(path.read_text())
        policy_type = saved.pop("type", None) if isinstance(saved, dict) else None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise PolicyLoadError(f"{path} is not a policy config ({err})") from err
    if policy_type is None:
        raise PolicyLoadError(f"{path} has no 'type' field: it is not a LeRobot policy config (epg-lerobot runs epg_gaussian policies)")
    if policy_type != "epg_gaussian":  # checked before parsing: another type's fields fail obscurely
        raise PolicyLoadError(f"{directory} holds a '{policy_type}' policy; epg-lerobot runs epg_gaussian policies")
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "config.json").write_text(json.dumps(saved))
        try:
            with draccus.config_type("json"):
                return draccus.parse(EPGGaussianConfig, str(Path(tmp) / "config.json"), args=[])
        except (PolicyFeatureError, draccus.utils.DecodingError, TypeError) as err:
            raise PolicyLoadError(f"{path} is not a valid epg_gaussian config: {err}") from err


def load_policy(path: str | Path, check_renderer: bool = True) -> LoadedPolicy:
    from lerobot.policies.factory import make_pre_post_processors

    from epg_lerobot.policies.epg_gaussian.configuration_epg_gaussian import PolicyFeatureError
    from epg_lerobot.policies.epg_gaussian.modeling_epg_gaussian import EPGGaussianPolicy

    directory = resolve_policy_dir(path)
    if not (directory / "model.safetensors").exists():
        raise PolicyLoadError(f"{directory} has no model.safetensors")
    config = read_policy_config(directory)
    meta = json.loads((directory / POLICY_SIDECAR).read_text()) if (directory / POLICY_SIDECAR).exists() else {}
    if check_renderer and config.image_key is not None:  # LeRobot saves config.renderer; older policies: the sidecar
        check_renderer_id(config.renderer or meta.get("renderer"), f"policy {directory}")
    from safetensors import SafetensorError

    try:
        policy = EPGGaussianPolicy.from_pretrained(directory, config=config)
    except SafetensorError as err:
        raise PolicyLoadError(f"{directory / 'model.safetensors'} is damaged or not a safetensors file ({err})") from err
    except PolicyFeatureError as err:  # the features come from config.json
        raise PolicyLoadError(f"{directory / 'config.json'}: {err}") from err
    policy.eval()
    pre, post = make_pre_post_processors(config, pretrained_path=str(directory))
    return LoadedPolicy(policy, pre, post, meta)


def make_state_policy(obs_dim: int, action_dim: int, log_std_init: float = -0.5) -> LoadedPolicy:
    """The paper's state-space policy: two tanh layers of 10 x action-dim units, no demo, no normalisation stats."""
    from lerobot.configs import NormalizationMode
    from lerobot.configs.types import FeatureType, PolicyFeature
    from lerobot.policies.factory import make_pre_post_processors

    import epg_lerobot.policies.epg_gaussian  # noqa: F401
    from epg_lerobot.policies.epg_gaussian.configuration_epg_gaussian import EPGGaussianConfig
    from epg_lerobot.policies.epg_gaussian.modeling_epg_gaussian import EPGGaussianPolicy

    config = EPGGaussianConfig(
        hidden_dim=10 * action_dim,
        log_std_init=log_std_init,
        input_features={"observation.state": PolicyFeature(FeatureType.STATE, (obs_dim,))},
        output_features={"action": PolicyFeature(FeatureType.ACTION, (action_dim,))},
        normalization_mapping={"STATE": NormalizationMode.IDENTITY, "ACTION": NormalizationMode.IDENTITY},
    )
    pre, post = make_pre_post_processors(config, dataset_stats=None)
    return LoadedPolicy(EPGGaussianPolicy(config), pre, post)


def save_policy(directory: str | Path, loaded: LoadedPolicy, **meta) -> Path:
    directory = Path(directory)
    if loaded.policy.config.image_key is not None:
        loaded.policy.config.renderer = RENDERER_ID  # its images come from this renderer (datasets are checked against it)
    loaded.policy.save_pretrained(directory)
    loaded.preprocessor.save_pretrained(directory)
    loaded.postprocessor.save_pretrained(directory)
    sidecar = {**loaded.meta, **meta}
    if loaded.policy.config.image_key is not None:  # a state-only policy never saw a rendered image
        sidecar["renderer"] = RENDERER_ID
    (directory / POLICY_SIDECAR).write_text(json.dumps(sidecar, indent=2))
    return directory
