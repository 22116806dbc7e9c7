"""The configuration of `epg-train` (`TrainConfig`): which dataset, a fresh policy's knobs or a saved policy,
and the run's bookkeeping. It imports no torch, so --help and a bad flag answer at once."""

from dataclasses import dataclass, field

from epg_lerobot.configs.dataset import DatasetArgs
from epg_lerobot.configs.policy import EPGGaussianArchitecture


@dataclass
class TrainConfig:
    dataset: DatasetArgs = field(default_factory=DatasetArgs)
    task: str | None = None  # the Meta-World task, for the default folders (none: the dataset's own, else door-open-v3)
    policy: EPGGaussianArchitecture = field(default_factory=EPGGaussianArchitecture)  # a fresh policy's knobs (--policy.hidden_dim 64, ...)
    policy_path: str | None = None  # --policy.path: start from a saved policy (its config, weights, stats)
    output_dir: str | None = None  # where checkpoints and the policy go (none: the task's, policies/door_bc for the door)
    steps: int = 3000  # gradient steps
    batch_size: int = 64  # frames per step
    seed: int = 0  # initial weights, minibatches and image shifts
    save_freq: int = 1000  # steps between checkpoints
    log_freq: int = 50  # steps between train_log.jsonl rows
    resume: bool = False  # continue from output_dir/checkpoints/last
    overwrite: bool = False  # replace an existing output_dir

    def validate(self) -> None:
        for name in ("steps", "batch_size", "save_freq", "log_freq"):
            if getattr(self, name) < 1:
                raise ValueError(f"--{name} must be >= 1, got {getattr(self, name)}")
        self.policy.check_shift_augment()
        if self.resume and self.overwrite:
            raise ValueError("--resume and --overwrite contradict each other; pass one")
