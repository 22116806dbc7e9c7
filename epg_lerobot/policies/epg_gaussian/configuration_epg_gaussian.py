"""Configuration of the paper's Gaussian image policy (Cao et al. 2020, section 5.2)."""

from dataclasses import dataclass, field

from lerobot.configs import NormalizationMode, PreTrainedConfig
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.optim import AdamConfig
from lerobot.utils.constants import ACTION, OBS_STATE

from epg_lerobot.configs.policy import EPGGaussianArchitecture


class PolicyFeatureError(ValueError):
    """Dataset or env features that this policy cannot consume."""


@PreTrainedConfig.register_subclass("epg_gaussian")
@dataclass
class EPGGaussianConfig(PreTrainedConfig, EPGGaussianArchitecture):
    """48x48 RGB (+ optional hand state) -> two conv layers -> two tanh FC layers of 100 -> Gaussian action.

    Without an image feature it is the paper's state-space MLP: state -> two tanh FC layers -> Gaussian.

    The action distribution is a diagonal Gaussian whose mean *and* log-std come from the network, so that
    EPG's parameter perturbations change both what the policy does and how much it explores. Actions are
    not normalised (IDENTITY): the Gaussian lives in the env's own [-1, 1] action box, where PPO samples
    and where the KL between elites is measured.

    Its own knobs (image size, layers, log-std range, BC step size) come from EPGGaussianArchitecture.
    """

    # LeRobot's own fields, declared again only to give them a --help line
    n_obs_steps: int = 1  # observation steps per action (1: no history)
    input_features: dict[str, PolicyFeature] | None = field(default_factory=dict)  # filled from the dataset
    output_features: dict[str, PolicyFeature] | None = field(default_factory=dict)  # filled from the dataset
    repo_id: str | None = None  # Hub repo id for push_to_hub

    renderer: str | None = None  # the renderer of the images it learned from (the dataset's); checked on loading
    camera: str | None = None  # the Meta-World camera those images came from (the dataset's); a run through another is refused
    normalization_mapping: dict[str, NormalizationMode] = field(  # normalisation per feature type
        default_factory=lambda: {
            "VISUAL": NormalizationMode.MEAN_STD,
            "STATE": NormalizationMode.MEAN_STD,
            "ACTION": NormalizationMode.IDENTITY,
        }
    )
    device: str | None = "cpu"  # torch device
    push_to_hub: bool = False  # LeRobot's upload after training (epg-lerobot never fetches or pushes)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.check_shift_augment()  # lerobot-train builds this config without epg-train's checks

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> None:
        return None

    @property
    def reward_delta_indices(self) -> None:
        return None

    def get_optimizer_preset(self) -> AdamConfig:
        return AdamConfig(lr=self.optimizer_lr)

    def get_scheduler_preset(self) -> None:
        return None

    @property
    def image_key(self) -> str | None:
        """None for a state-only policy (the paper's MLP for the Gym experiments)."""
        return next(iter(self.image_features), None)

    @property
    def action_dim(self) -> int:
        return self.action_feature.shape[0]

    def validate_features(self) -> None:
        """Fail before training with a message that says which feature is wrong and what is expected."""
        images = self.image_features
        if len(images) > 1:
            raise PolicyFeatureError(f"epg_gaussian takes at most one camera image feature, found {sorted(images)}")
        if not images and not (self.use_state and self.robot_state_feature is not None):
            raise PolicyFeatureError(f"epg_gaussian needs a camera image or an '{OBS_STATE}' feature; the data has neither")
        shape = tuple(next(iter(images.values())).shape) if images else None
        if images and shape != (3, self.image_size, self.image_size):
            raise PolicyFeatureError(
                f"epg_gaussian expects images of shape (3, {self.image_size}, {self.image_size}), the data has "
                f"{shape}; record at --image-size {self.image_size} or set --policy.image_size {shape[-1]}"
            )
        if self.action_feature is None:
            raise PolicyFeatureError(f"epg_gaussian needs an '{ACTION}' feature, the data has none")
        if self.action_feature.type is not FeatureType.ACTION or len(self.action_feature.shape) != 1:
            raise PolicyFeatureError(f"'{ACTION}' must be a 1-D action vector, got {self.action_feature}")
        if self.use_state and self.robot_state_feature is None:
            raise PolicyFeatureError(f"use_state is on but the data has no '{OBS_STATE}' feature; pass --policy.use_state false")
