"""The knobs of `epg-adapt --algo moved_demo` (--moved_demo.*), apart from the algorithm so that parsing
them imports no torch."""

from dataclasses import dataclass


@dataclass
class MovedDemoConfig:
    episodes: int = 44  # moved demos per generation, each at the door its training seed draws
    steps: int = 1000  # Adam steps per generation, on every moved demo so far
    batch_size: int = 128  # frames per step

    def validate(self) -> None:
        for name in ("episodes", "steps", "batch_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"--moved_demo.{name} must be >= 1, got {getattr(self, name)}")
