"""Scenarios of every Meta-World v3 task (issue #31): where the task's object (and goal) stand, by offsets from
the task's nominal scene, with the door's grammar (`--object-offset 0.05`, `--object-region workspace`).

A task's workspace, horizon and camera are measured, not guessed: `experiments/task_workspaces.py` sweeps object
offsets with the task's scripted expert (>= 9 of 10 jittered episodes) and writes `task_workspaces.json` beside
this file; validation refuses an offset outside it, naming the limit. The door stays a `DoorScenario` (its
handle, hinge and measured workspace); `SceneFlags` is what a CLI parses and turns into the one or the other.
"""

import dataclasses
import json
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import numpy as np

from epg_lerobot.envs.scenario import (
    DOOR_TASK,
    DoorScenario,
    Offset,
    OffsetRegion,
    Reward,
    ScenarioError,
    check_episode_settings,
    check_region_strata,
    offset_file_name,
    parse_region,
)
from epg_lerobot.envs.task_names import check_task

WORKSPACES_FILE = Path(__file__).with_name("task_workspaces.json")
DOOR_HORIZON, DOOR_CAMERA = DoorScenario.horizon, DoorScenario.camera  # the door's defaults (its fields')


def known_task(name: str) -> str:
    """check_task, as the ScenarioError every scene flag raises."""
    try:
        return check_task(name)
    except ValueError as err:
        raise ScenarioError(str(err)) from err


@dataclass(frozen=True)
class TaskDefaults:
    """What was measured of a task: its object workspace (offsets from nominal, m), the horizon its expert
    needs, its policy camera, its goal's own randomisation range (offsets from nominal) where it has one, and
    what epg-adapt rewards (experiments/task_table.py: progress unless success alone validated higher)."""

    workspace: OffsetRegion
    horizon: int
    camera: str
    goal_low: tuple[float, ...] | None
    goal_high: tuple[float, ...] | None
    reward: Reward


@cache
def _measured() -> dict:
    return json.loads(WORKSPACES_FILE.read_text()) if WORKSPACES_FILE.exists() else {}


def task_defaults(task: str) -> TaskDefaults:
    entry = _measured().get(task)
    if entry is None:
        raise ScenarioError(
            f"{task} has no measured workspace in {WORKSPACES_FILE.name}: run experiments/task_workspaces.py --tasks {task}"
        )
    low, high = zip(entry["x"], entry["y"], (0.0, 0.0), strict=True)
    goal = entry.get("goal")
    return TaskDefaults(
        OffsetRegion(tuple(low), tuple(high)),
        entry["horizon"],
        entry["camera"],
        tuple(goal["low"]) if goal else None,
        tuple(goal["high"]) if goal else None,
        entry["reward"],
    )


def policy_camera(task: str) -> str:
    """The camera a task's policy sees through unless told: the door's corner4, any other task's the one its camera
    sweep chose by BC success at nominal (experiments/task_cameras.py, in the task file)."""
    task = known_task(task)
    return DOOR_CAMERA if task == DOOR_TASK else task_defaults(task).camera


def adapt_reward(task: str) -> Reward:
    """What epg-adapt rewards unless told: the door's sparse reward (its measured main job), any other task's measured
    choice (the progress reward, 1 on success else half the best progress, unless success alone validated higher)."""
    task = known_task(task)
    return "sparse" if task == DOOR_TASK else task_defaults(task).reward


def _zero_offset() -> Offset:
    return Offset((0.0, 0.0, 0.0))


def _check_inside(what: str, offset, low, high, task: str, limit: str) -> None:
    for axis, value, lo, hi in zip("xyz", offset, low, high, strict=True):
        if not lo - 1e-9 <= value <= hi + 1e-9:
            raise ScenarioError(f"{what} {axis} = {value} m is outside {task}'s {limit} [{lo}, {hi}] m")


@dataclass
class TaskScenario:
    """One configuration of a Meta-World task other than the door: the object moved by object_offset from the
    task's nominal scene (the centre of its randomisation range), the goal by goal_offset where the task has
    one, +-jitter on the object's x and y and on the hand's start per episode seed."""

    task: str
    object_offset: Offset = field(default_factory=_zero_offset)
    goal_offset: Offset = field(default_factory=_zero_offset)
    object_region: str | None = None
    region_strata: int = 0  # with a region: N draws offsets over its N x N cells in turn by seed (DoorScenario's)
    jitter: float = 0.01
    horizon: int = DOOR_HORIZON
    camera: str = DOOR_CAMERA
    image_size: int = 48
    reward: Reward = "sparse"

    def __post_init__(self) -> None:
        self.object_offset = Offset(self.object_offset)
        self.goal_offset = Offset(self.goal_offset)

    @property
    def defaults(self) -> TaskDefaults:
        return task_defaults(self.task)

    offset_key = "object_offset"  # what reports and logs call the offset

    @property
    def offset(self) -> Offset:
        return self.object_offset

    @property
    def region_spec(self) -> str | None:
        return self.object_region

    @property
    def region(self) -> OffsetRegion | None:
        return parse_region(self.object_region, self.defaults.workspace) if self.object_region is not None else None

    def episode_offset(self, seed: int) -> np.ndarray:
        """The object offset of the episode with `seed`: object_offset, or a draw from the region by the seed."""
        if self.object_region is None:
            return np.asarray(self.object_offset, dtype=np.float64)
        return np.asarray(self.region.draw_for_seed(seed, self.region_strata))

    def at(self, offset) -> "TaskScenario":
        return dataclasses.replace(self, object_offset=Offset(offset), object_region=None)

    def with_region(self, region: str) -> "TaskScenario":
        return dataclasses.replace(self, object_region=region)

    def plain(self) -> "TaskScenario":
        return dataclasses.replace(self)

    @property
    def name(self) -> str:
        where = f"region {self.object_region}" if self.object_region is not None else str(tuple(self.object_offset))
        goal = f" goal {tuple(self.goal_offset)}" if any(self.goal_offset) else ""
        return f"{self.task} {where}{goal}"

    @property
    def dir_name(self) -> str:
        goal = f"_goal{offset_file_name(self.goal_offset, None)}" if any(self.goal_offset) else ""
        return f"{self.task.removesuffix('-v3')}{offset_file_name(self.object_offset, self.object_region)}{goal}"

    def describe_failure(self, seed: int) -> str:
        return f"did not solve {self.task} with the object offset {np.round(self.episode_offset(seed), 3).tolist()} (seed {seed})"

    return_bounds = DoorScenario.return_bounds  # the same rewards, the same bounds

    def to_dict(self) -> dict:
        return {
            f.name: [float(v) for v in value] if isinstance(value := getattr(self, f.name), tuple) else value
            for f in dataclasses.fields(self)
        }

    def validate(self, workspace: bool = True) -> "TaskScenario":
        """Raise ScenarioError naming the violated limit; return self. `workspace=False` skips the measured
        limits (what measuring them needs)."""
        known_task(self.task)
        if self.task == DOOR_TASK:
            raise ScenarioError(f"{DOOR_TASK} is the door: a DoorScenario places it (--door-offset, --handle-offset, --door-angle)")
        check_episode_settings(self)
        check_region_strata(self)
        if workspace:
            self._check_workspace()
        return self

    def _check_workspace(self) -> None:
        defaults = self.defaults
        space = defaults.workspace
        limit = "measured workspace (where its scripted expert still solves >= 9 of 10 jittered episodes)"
        if self.object_region is None:
            _check_inside("object_offset", self.object_offset, space.low, space.high, self.task, limit)
        else:  # the region replaces the offset (a CLI's default offset is not checked against it)
            region = self.region
            for corner in region.corners():
                _check_inside(f"object_region {self.object_region!r}: corner", corner, space.low, space.high, self.task, limit)
        if any(self.goal_offset):
            if defaults.goal_low is None:
                raise ScenarioError(f"{self.task} has no goal to move: drop --goal-offset")
            _check_inside(
                "goal_offset", self.goal_offset, defaults.goal_low, defaults.goal_high, self.task, "goal range (Meta-World's own)"
            )


Scenario = DoorScenario | TaskScenario


@dataclass
class SceneFlags(DoorScenario):
    """A CLI's scene flags: `--task` and every scenario flag, flat. For the door (the default task) they make a
    DoorScenario, `--object-offset` / `--object-region` being --door-offset / --door-region under their general
    names; for any other task a TaskScenario, where --door-offset / --door-region move its object (so a CLI's
    default offset holds for every task) and the door's handle and hinge flags are refused."""

    task: str = DOOR_TASK  # Meta-World v3 task (door-open-v3, drawer-open-v3, ...; LeRobot's and Meta-World's names)
    object_offset: Offset | None = None  # the task's object shift in m ("0.05": dx = dy, dz = 0); none: --door-offset's
    goal_offset: Offset = field(default_factory=_zero_offset)  # the goal's shift in m, for tasks that have a goal
    object_region: str | None = None  # "workspace" or "x0:x1,y0:y1,z0:z1" (m), drawn per episode (--door-region's general name)
    horizon: int | None = None  # steps before an episode is truncated (none: the task's measured one; the door's 150)
    camera: str | None = None  # Meta-World camera the policy sees through (none: the task's; the door's corner4)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.object_offset = None if self.object_offset is None else Offset(self.object_offset)
        self.goal_offset = Offset(self.goal_offset)

    def plain(self) -> "DoorScenario | TaskScenario":
        task = known_task(self.task)
        if self.object_region is not None and self.door_region is not None and self.object_region != self.door_region:
            raise ScenarioError("--object-region and --door-region name one thing: pass one")
        offset = self.door_offset if self.object_offset is None else self.object_offset
        region = self.object_region if self.object_region is not None else self.door_region
        reward = self.reward if self.reward is not None else adapt_reward(task)
        common = {"jitter": self.jitter, "image_size": self.image_size, "reward": reward, "region_strata": self.region_strata}
        if task == DOOR_TASK:
            if any(self.goal_offset):
                raise ScenarioError("the door has no goal to move: drop --goal-offset")
            door = {"handle_offset": self.handle_offset, "door_angle": self.door_angle}
            return DoorScenario(
                door_offset=offset,
                door_region=region,
                horizon=self.horizon or DOOR_HORIZON,
                camera=self.camera or DOOR_CAMERA,
                **door,
                **common,
            )
        if any(self.handle_offset) or self.door_angle != 0.0:
            raise ScenarioError(f"--handle-offset and --door-angle are the door's: {task} has neither")
        defaults = task_defaults(task)
        return TaskScenario(
            task,
            offset,
            self.goal_offset,
            region,
            horizon=self.horizon or defaults.horizon,
            camera=self.camera or defaults.camera,
            **common,
        )

    def validate(self) -> "SceneFlags":
        self.plain().validate()
        return self


def scenario_from_dict(saved: dict) -> "DoorScenario | TaskScenario":
    """The scenario a sidecar or log saved (`to_dict`): a task's, or the door's (which saves no task)."""
    if saved.get("task", DOOR_TASK) != DOOR_TASK:
        return TaskScenario(**saved)
    return DoorScenario(**{k: v for k, v in saved.items() if k != "task"})


def goal_range(low: np.ndarray, high: np.ndarray, nominal: np.ndarray) -> dict | None:
    """A task's goal range as offsets from its nominal scene (the reset vector's last 3 entries), or None."""
    if len(low) < 6:
        return None
    return {"low": [round(float(v), 4) for v in low[3:6] - nominal[3:6]], "high": [round(float(v), 4) for v in high[3:6] - nominal[3:6]]}
