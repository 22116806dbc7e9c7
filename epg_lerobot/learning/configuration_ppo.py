"""PPO's knobs, shared by EPG's optimal mutation (--epg.ppo.*) and the BC + PPO baseline; apart from
`learning.ppo` so that --help and a bad flag answer without importing torch."""

from dataclasses import dataclass
from typing import Literal

PPOForm = Literal["clip", "kl"]  # named: draccus shows a field's help only where its type is a plain name


@dataclass
class PPOConfig:
    form: PPOForm = "clip"  # clipped surrogate, or the KL-penalty form (paper eq. 7)
    epochs: int = 4  # passes over an elite's episodes per update
    minibatch_size: int = 64  # transitions per gradient step
    lr: float = 1e-4  # Adam step size of the policy
    clip: float = 0.2  # ratio clip of the clipped form
    kl_target: float = 0.02  # both forms stop an update once a minibatch's KL(old || new) passes 1.5x this
    kl_beta0: float = 1.0  # first KL penalty weight of the KL form (doubled above 1.5x target, halved below target / 1.5)
    normalize_advantages: bool = False  # with 0/1 rewards, rescaling near-zero advantages only amplifies noise
    gamma: float = 0.99  # discount
    gae_lambda: float = 0.95  # GAE lambda
    max_grad_norm: float = 0.5  # gradient norm clip
    value_lr: float = 1e-3  # Adam step size of the value network
    value_epochs: int = 4  # passes of the value fit per generation

    def validate(self, flag: str = "--epg.ppo") -> None:
        """`flag`: where the user set these (EPG's --epg.ppo.* or the baseline's --ppo.*)."""
        if self.form not in ("clip", "kl"):
            raise ValueError(f"{flag}.form must be 'clip' or 'kl', got {self.form!r}")
        for name in ("epochs", "minibatch_size", "value_epochs"):
            if getattr(self, name) < 1:
                raise ValueError(f"{flag}.{name} must be >= 1, got {getattr(self, name)}")
        for name in ("lr", "value_lr", "clip", "kl_target", "kl_beta0", "max_grad_norm"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{flag}.{name} must be > 0, got {getattr(self, name)}")
        if not (0 < self.gamma <= 1 and 0 <= self.gae_lambda <= 1):
            raise ValueError(f"{flag}.gamma must be in (0, 1] and {flag}.gae_lambda in [0, 1]")
