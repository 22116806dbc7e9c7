"""A curriculum over a door region (issue #17): train first where the demo's door stood, and widen the
region each time the policy masters it. With a single offset instead of a region, the stages walk the
offset out from the demo's scene along the line to it (issue #31: tasks whose BC never succeeds at the shift
give EPG a fitness of 0 everywhere, so it needs a nearer scene first). With `walks="scene"` the stages walk a
door's scene change out instead (the handle moved along the leaf, the door ajar), the place whole (issue #32).

A policy cloned from one demo opens the door near the demo's position and fails far from it. Asked for the
whole workspace at once, EPG's few episodes per individual land anywhere, a mutant that fixes a far corner
breaks the near one unseen, and the acceptance test's 4 episodes let such children through (measured: 35% ->
65% -> 25% validation over 60k steps, docs/results/workspace.md). Each stage here is a region only a little wider than the last
mastered one, so adapting to it is the single-offset problem again, which EPG solves in a few thousand steps.
"""

import dataclasses
import itertools
from dataclasses import dataclass
from typing import Literal

import numpy as np

from epg_lerobot.envs.task_scenario import Scenario

Walk = Literal["place", "scene"]


@dataclass
class CurriculumConfig:
    start: float = 0.0  # train first on this fraction of --door-region around the demo's door, or of the way to --door-offset (0: off)
    widen_by: float = 0.25  # the fraction added each time validation on the current stage reaches --curriculum.widen_at
    widen_at: float = 0.8  # validation success on the current stage that widens it (0: every generation, a fixed schedule)
    unsolved_start: float = 0.25  # without --curriculum.start: start here when the start solves no validation episode (0: never)
    retreat: bool = True  # a stage where no validation episode succeeds: back halfway to the last mastered one (to widen_by / 8 past it)
    unsolved_after: int = 0  # with unsolved_start: first train this many generations at the target, start if none succeeded (0: at once)
    target_budget: bool = True  # with a curriculum: --env_steps counts steps at the target; the stages run on top, up to as many again
    walks: Walk = "place"  # what the stages walk out: place (the region or offset), scene (the door's handle offset and angle)

    def validate(self) -> None:
        if self.unsolved_after < 0:
            raise ValueError(f"--curriculum.unsolved_after counts generations: >= 0, got {self.unsolved_after}")
        if not all(0 <= v <= 1 for v in (self.start, self.widen_at, self.unsolved_start)) or not 0 < self.widen_by <= 1:
            raise ValueError(
                "--curriculum.start, --curriculum.widen_at and --curriculum.unsolved_start must be in [0, 1], "
                f"--curriculum.widen_by in (0, 1]; got {self.start}, {self.widen_at}, {self.unsolved_start}, {self.widen_by}"
            )

    @property
    def enabled(self) -> bool:
        return self.start > 0

    def first_fraction(self) -> float:
        return self.start if self.enabled else 1.0

    def starts_unsolved(self, scenario: Scenario, start_success: float) -> bool:
        """Whether a run without --curriculum.start begins one: its starting policy solved none of the scenario's
        validation episodes, so EPG's sparse fitness is 0 for every individual and has nothing to select on."""
        return not self.enabled and self.unsolved_start > 0 and self.can_stage(scenario) and start_success == 0

    def can_stage(self, scenario: Scenario) -> bool:
        """Whether there is a nearer scene to start from: a region or an offset other than the demo's (place), or a
        door whose handle is moved or which starts ajar (scene)."""
        if self.walks == "scene":
            return bool(getattr(scenario, "door_angle", 0.0) or any(getattr(scenario, "handle_offset", ())))
        return scenario.region_spec is not None or any(scenario.offset)

    def stage(self, scenario: Scenario, fraction: float) -> Scenario:
        """The scene `fraction` of the way from the demo's to `scenario` (itself at 1)."""
        return stage_scenario(scenario, fraction) if self.walks == "place" else scene_stage(scenario, fraction)

    def blind(self, generation_rows: list[dict]) -> bool:
        """Whether the first `unsolved_after` generations, trained at the target, found no success at all: every
        individual's fitness 0 (the sparse reward's), so the start's 0% was not EPG's exploration finding nothing
        by chance but nothing to find nearby (drawer-open's EPG escapes its 0% start on 3 of 3 seeds)."""
        k = self.unsolved_after
        return k > 0 and len(generation_rows) == k and all(r.get("fitness_max", float("inf")) <= 0 for r in generation_rows)

    def next_stage(self, fraction: float, mastered: float, stage_success: float) -> tuple[float, float]:
        """(the next stage, the last mastered one) after a validation of `stage_success` on stage `fraction`.

        Widen on mastery. A stage where no validation episode succeeds gives EPG nothing to select on (measured:
        assembly-v3 mastered a quarter of the way, then 0% for 14k steps at half), so it retreats halfway
        towards the last mastered stage (0: the demo's scene), down to widen_by / 8 beyond it."""
        if stage_success >= self.widen_at:
            return min(1.0, fraction + self.widen_by), fraction
        if self.retreat and stage_success == 0 and fraction - mastered > self.widen_by / 8 + 1e-9:
            return (mastered + fraction) / 2, mastered
        return fraction, mastered


def stage_scenario(scenario: Scenario, fraction: float) -> Scenario:
    """`scenario` with its region shrunk to `fraction` of its extent towards the demo's door (offset 0,
    moved into the region if it lies outside), or without a region its offset scaled by `fraction`; the
    scenario itself at fraction 1."""
    if fraction >= 1:
        return scenario
    region = scenario.region
    if region is None:
        return scenario.at(fraction * np.asarray(scenario.offset, dtype=np.float64))
    low, high = np.asarray(region.low), np.asarray(region.high)
    centre = np.clip(0.0, low, high)
    low, high = centre + fraction * (low - centre), centre + fraction * (high - centre)
    text = ",".join(f"{lo:.4f}:{hi:.4f}" for lo, hi in zip(low, high, strict=True))
    return scenario.with_region(text)


def scene_stage(scenario: Scenario, fraction: float) -> Scenario:
    """`scenario` (a door's) with its handle offset and hinge angle scaled by `fraction` from the demo's (none),
    its place (offset or region) whole: for a change that moving the demo does not cover (issue #32), where the
    workspace policy opens the unchanged door everywhere."""
    if fraction >= 1:
        return scenario
    return dataclasses.replace(
        scenario.plain(), handle_offset=tuple(fraction * np.asarray(scenario.handle_offset)), door_angle=fraction * scenario.door_angle
    )


def at_target(row: dict) -> bool:
    """Whether a metrics row's generation trained and validated at the target itself, not a nearer stage."""
    return row.get("region_fraction", 1.0) >= 1.0


def steps_at_target(rows: list[dict]) -> int:
    """Learning steps of the generations trained at the target (all of them without a curriculum)."""
    return sum(now["env_steps"] - before["env_steps"] for before, now in itertools.pairwise(rows) if at_target(now))


def budget_spent(env_steps: int, target_budget: bool, total_steps: int, target_steps: int) -> bool:
    """Whether a run's learning budget is spent: `env_steps` learning steps, or with `target_budget` (a curriculum
    running under --curriculum.target_budget) `env_steps` at the target, the stages before it on top up to
    `env_steps` more (issue #31: push-v3's curriculum reached the shift with 4.5k of its 20k steps)."""
    if target_budget:
        return target_steps >= env_steps or total_steps >= 2 * env_steps
    return total_steps >= env_steps
