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


@dataclass
class LoadedPolicy:
    policy: "torch.nn.Module"
    preprocessor: object
    postprocessor: object
    meta: dict = field(default_factory=dict)

    def batch(self, observation: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
        """Env observations (batched numpy, LeRobot keys pixels/agent_pos) -> normalised policy batch."""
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
