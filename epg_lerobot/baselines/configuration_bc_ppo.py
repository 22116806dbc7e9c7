"""The knobs of `epg-adapt --algo ppo` (--ppo.*): PPO's own (the same as --epg.ppo.*) and the episodes of one
iteration; apart from the algorithm so that parsing them imports no torch."""

from dataclasses import dataclass

from epg_lerobot.learning.configuration_ppo import PPOConfig


@dataclass
class BCPPOConfig(PPOConfig):
    episodes: int = 48  # episodes of the current policy per iteration (EPG's default 24 x 2: the same budget)

    def validate(self, flag: str = "--ppo") -> None:
        super().validate(flag)
        if self.episodes < 1:
            raise ValueError(f"{flag}.episodes must be >= 1, got {self.episodes}")
