"""What every --algo is to the runner (`adapt.py`): built from its own config, set up with the run's context,
asked for one generation at a time, closed when the run ends. The runner knows nothing else of it."""

import torch

from epg_lerobot.learning.context import AdaptContext, GenerationResult


class Algorithm:
    """One --algo. A subclass implements `generation`; the rest has defaults that suit a single policy."""

    elite_kind = "best"  # what run.mcap calls the episodes `elites` picks: "elite" (selected individuals) or "best"
    parent: int | None = None  # the population index of the unperturbed parent, where the population holds one
    ctx: AdaptContext

    def setup(self, ctx: AdaptContext) -> None:
        """Bind to the run's policy, envs and generators (once its inputs are checked and its folder made)."""
        self.ctx = ctx

    def generation(self, generation: int, mu: torch.Tensor) -> GenerationResult:
        """Generation `generation` from the mean `mu`: the child, the learning steps it cost, what it did."""
        raise NotImplementedError

    def elites(self, result: GenerationResult) -> list[bool]:
        """Per episode of `result`: whether it is an elite's (what `--log_episodes elites` logs)."""
        return [False] * len(result.episodes)

    def close(self) -> None:
        """Free what `setup` made."""


def episodes_of(result: GenerationResult, individuals) -> list[bool]:
    """Per episode of `result`: whether one of `individuals` (population indices) ran it."""
    chosen = {int(i) for i in individuals}
    return [int(ep.job.tag["individual"]) in chosen for ep in result.episodes]
