"""The epg_gaussian policy's own knobs, as a plain dataclass: `EPGGaussianConfig` (LeRobot's PreTrainedConfig,
whose package imports torch and torchvision) inherits them, and epg-train parses them as --policy.* without
that import, so its --help and flag errors answer at once."""

from dataclasses import dataclass
from typing import Literal

MAX_SHIFT_AUGMENT = 8  # pixels of a 48-pixel image
BCLoss = Literal["auto", "nll", "mse"]  # named: draccus shows a field's help only where its type is a plain name


@dataclass
class EPGGaussianArchitecture:
    image_size: int = 48  # side of the square camera image in pixels
    conv_channels: tuple[int, int] = (16, 32)  # channels of the two conv layers
    conv_kernel: int = 5  # their kernel size
    conv_stride: int = 2  # their stride
    hidden_dim: int = 100  # units of each of the two tanh FC layers
    use_state: bool = True  # feed the hand state beside the image
    log_std_init: float = -1.0  # log-std of the action Gaussian at initialisation
    log_std_min: float = -5.0  # lower bound of the squashed log-std
    log_std_max: float = 1.0  # upper bound of the squashed log-std
    optimizer_lr: float = 1e-3  # Adam step size of behaviour cloning
    shift_augment: int = 2  # training only: images shifted by up to this many pixels (DrQ; 0 = off), under lerobot-train too
    bc_loss: BCLoss = "auto"  # nll: of the demo actions (paper eq. 1); mse: the mean's squared error; auto: mse on moved demos, else nll

    def check_shift_augment(self) -> None:
        """One bound for both builders: epg-train's flags and the config lerobot-train builds."""
        if not 0 <= self.shift_augment <= MAX_SHIFT_AUGMENT:
            raise ValueError(f"--policy.shift_augment must be in [0, {MAX_SHIFT_AUGMENT}] pixels, got {self.shift_augment}")
