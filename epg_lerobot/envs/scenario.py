"""Door scenarios: where the door, its handle and the robot's hand start, and what the robot is rewarded for.

A scenario is a plain dataclass so that it travels through draccus flags, JSON metadata, MCAP logs and
worker processes unchanged. `validate()` refuses configurations that the Sawyer cannot solve, naming the
limit, before any MuJoCo model is built.
"""

import dataclasses
import math
import re
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

NOMINAL_DOOR_POS = (0.1, 0.95, 0.15)
NOMINAL_HAND_POS = (0.0, 0.6, 0.2)
# Meta-World's door-open-v3 mocap box (hand_low / hand_high): the hand can never leave it.
MOCAP_LOW = (-0.5, 0.40, 0.05)
MOCAP_HIGH = (0.5, 1.0, 0.5)
REACH_MARGIN = 0.0
# Handle geometry (doorlockB.xml): the hinge is at door + (-0.185, -0.1, 0); the "handle" geom, whose
# position Meta-World observes and tests for success, sits at its compiled mesh centre from the hinge.
HINGE_FROM_DOOR = (-0.185, -0.1, 0.0)
HANDLE_FROM_HINGE = (0.37572, -0.10714, 0.0)
# Meta-World's success test: |handle x - target x| <= 0.08, target = door + (-0.3, -0.45, 0).
TARGET_FROM_DOOR = (-0.3, -0.45, 0.0)
SUCCESS_TOLERANCE = 0.08
HINGE_RANGE = (-2.0, 0.0)

Reward = Literal["sparse", "dense", "progress"]  # named: draccus shows a field's help only where its type is a plain name

# The door workspace, measured: inside it Meta-World's scripted expert opens the door in >= 9 of 10 jittered
# episodes; outside it fails (y > +0.12: beyond the arm's forward reach; dx + dy < -0.10: the door stands so
# close on the robot's left that the opening leaf runs into the arm; dz > 0.02: the raised handle slips).
DOOR_OFFSET_X_RANGE = (-0.10, 0.15)
DOOR_OFFSET_Y_RANGE = (-0.10, 0.12)
DOOR_OFFSET_Z_RANGE = (0.0, 0.02)
DOOR_OFFSET_MIN_XY_SUM = -0.10  # below 0 the door sinks into the table; above 5 cm it floats
HANDLE_OFFSET_X_RANGE = (-0.12, 0.03)  # along the door leaf; beyond these the handle leaves the leaf
HANDLE_OFFSET_Z_RANGE = (-0.10, 0.10)
WORKSPACE_RANGES = (DOOR_OFFSET_X_RANGE, DOOR_OFFSET_Y_RANGE, DOOR_OFFSET_Z_RANGE)
MAX_JITTER = 0.03
CAMERAS = ("corner4", "corner", "corner2", "corner3", "topview", "behindGripper")

Vec3 = tuple[float, float, float]
DOOR_TASK = "door-open-v3"  # the Meta-World task a DoorScenario is
WORKSPACE = "workspace"  # --door-region: the whole measured door workspace
REGION_STREAM = 0x9E610  # keys the region draw apart from the jitter, which uses the env's own generator
STRATA_STREAM = 0x57A7A  # keys the order in which stratified seeds visit a region's cells
MAX_STRATA = 10  # --region_strata: at most a 10 x 10 grid of cells


class ScenarioError(ValueError):
    """A door scenario the robot cannot solve, or a malformed scenario flag."""


class Offset(tuple):
    """An (dx, dy, dz) offset in metres. On the command line "0.05" means (0.05, 0.05, 0), "0.05,-0.02,0" all three."""

    def __new__(cls, value: "str | float | tuple | list" = (0.0, 0.0, 0.0)) -> "Offset":
        return super().__new__(cls, parse_offset(value))


def parse_offset(value: "str | float | tuple | list") -> Vec3:
    """Parse an offset: one number means dx = dy = value, dz = 0; three numbers give dx, dy, dz."""
    if isinstance(value, (int, float)):
        parts = [float(value)]
    elif not isinstance(value, str):  # tuple, list, or the generator dataclasses.asdict rebuilds tuples from
        parts = [float(v) for v in value]
    else:
        try:
            parts = [float(v) for v in value.replace(" ", "").strip("()[]").split(",") if v != ""]
        except ValueError as err:
            raise ScenarioError(f"offset {value!r} is not a number or a comma-separated triple dx,dy,dz") from err
    if len(parts) == 1:
        return (parts[0], parts[0], 0.0)
    if len(parts) == 3:
        return (parts[0], parts[1], parts[2])
    raise ScenarioError(f"offset {value!r} must be one number (dx = dy) or three numbers dx,dy,dz in metres")


@dataclass(frozen=True)
class OffsetRegion:
    """A box of object offsets (m), cut by x + y >= min_xy_sum (the door's workspace is: DOOR_OFFSET_MIN_XY_SUM):
    where a region scenario draws each episode's object (the door, for the door) from."""

    low: Vec3
    high: Vec3
    min_xy_sum: float = -math.inf

    def contains(self, offset) -> bool:
        x, y, z = offset
        inside = all(lo <= v <= hi for lo, v, hi in zip(self.low, offset, self.high, strict=True))
        return inside and x + y >= self.min_xy_sum

    def draw(self, rng: np.random.Generator) -> Vec3:
        """A uniform offset inside the region (rejection from the box; validation made sure it has room)."""
        while True:
            offset = tuple(float(v) for v in rng.uniform(self.low, self.high))
            if self.contains(offset):
                return offset

    def draw_for_seed(self, seed: int, strata: int = 0) -> Vec3:
        """Episode `seed`'s offset: uniform over the region, or with `strata` N uniform over one of its N x N
        cells (those with room), cell `seed` mod their number in a fixed shuffled order. Any run of consecutive
        seeds as long as the cells then puts one offset in each: the edges and corners as often as the middle,
        where a uniform draw leaves a cell empty (e^-k of the time with k draws a cell on average)."""
        rng = np.random.default_rng([REGION_STREAM, seed])
        if not strata:
            return self.draw(rng)
        cells = [cell for cell in self.cells(strata) if cell.has_room()]
        order = np.random.default_rng([STRATA_STREAM, len(cells)]).permutation(len(cells))
        return cells[order[seed % len(cells)]].draw(rng)

    def grid(self, n: int) -> list[Vec3]:
        """The centres of an n x n grid of cells over x and y, row by row from low y, at the middle z; a centre
        outside the region (x + y too small) is still listed: callers mark it."""
        xs = [self.low[0] + (i + 0.5) * (self.high[0] - self.low[0]) / n for i in range(n)]
        ys = [self.low[1] + (j + 0.5) * (self.high[1] - self.low[1]) / n for j in range(n)]
        z = (self.low[2] + self.high[2]) / 2
        return [(round(x, 6), round(y, 6), round(z, 6)) for y in ys for x in xs]

    def cells(self, n: int) -> list["OffsetRegion"]:
        """The n x n cells of `grid(n)` as regions (each the whole z range), tiling the box up to its edges."""
        xs = [self.low[0] + i * (self.high[0] - self.low[0]) / n for i in range(n + 1)]
        ys = [self.low[1] + j * (self.high[1] - self.low[1]) / n for j in range(n + 1)]
        return [
            OffsetRegion((xs[i], ys[j], self.low[2]), (xs[i + 1], ys[j + 1], self.high[2]), self.min_xy_sum)
            for j in range(n)
            for i in range(n)
        ]

    def area(self) -> float:
        """The x-y area (m^2) of the box above the x + y cut: the uniform draw's mass is proportional to it."""
        (x0, y0, _), (x1, y1, _) = self.low, self.high
        if self.min_xy_sum == -math.inf:
            return (x1 - x0) * (y1 - y0)

        def below(u: float) -> float:  # the area of {x + y < t} in a quadrant, u = t - the corner's x + y
            return max(u, 0.0) ** 2 / 2

        t = self.min_xy_sum
        cut = below(t - x0 - y0) - below(t - x1 - y0) - below(t - x0 - y1) + below(t - x1 - y1)
        return max(0.0, (x1 - x0) * (y1 - y0) - cut)

    def has_room(self) -> bool:
        """Whether any offset of the box lies inside the x + y cut."""
        return self.high[0] + self.high[1] >= self.min_xy_sum

    @property
    def spec(self) -> str:
        """The box as a --door-region text."""
        return ",".join(f"{lo:.6g}:{hi:.6g}" for lo, hi in zip(self.low, self.high, strict=True))

    def corners(self) -> list[Vec3]:
        return [(x, y, z) for x in (self.low[0], self.high[0]) for y in (self.low[1], self.high[1]) for z in (self.low[2], self.high[2])]


DOOR_WORKSPACE = OffsetRegion(*zip(*WORKSPACE_RANGES, strict=True), DOOR_OFFSET_MIN_XY_SUM)


def parse_region(text: str, workspace: OffsetRegion = DOOR_WORKSPACE) -> OffsetRegion:
    """ "workspace" (the task's: `workspace`), or "x0:x1,y0:y1,z0:z1" in m (an axis may be one number: fixed), e.g.
    "-0.05:0.1,-0.05:0.1,0"; a box keeps the workspace's x + y cut."""
    if text.strip() == WORKSPACE:
        return workspace
    axes = text.replace(" ", "").split(",")
    if len(axes) != 3:
        raise ScenarioError(f"door_region {text!r} must be 'workspace' or three ranges 'x0:x1,y0:y1,z0:z1' (m)")
    low, high = [], []
    for axis, part in zip("xyz", axes, strict=True):
        try:
            bounds = [float(v) for v in part.split(":")]
        except ValueError as err:
            raise ScenarioError(f"door_region {text!r}: {axis} range {part!r} is not 'low:high' or one number") from err
        if len(bounds) not in (1, 2) or bounds[0] > bounds[-1]:
            raise ScenarioError(f"door_region {text!r}: {axis} range {part!r} must be 'low:high' with low <= high, or one number")
        low.append(bounds[0])
        high.append(bounds[-1])
    return OffsetRegion(tuple(low), tuple(high), workspace.min_xy_sum)


def region_file_name(region: str) -> str:
    """A --door-region as part of a file name: "workspace", "-0.05to0.1_0to0.05_0"."""
    return re.sub(r"[^A-Za-z0-9.-]+", "_", region.replace(":", "to"))


def offset_file_name(offset, region: str | None) -> str:
    """An offset or region as a run name's tail: "0.05" (dx = dy, dz = 0), "0.05_-0.02_0", "_workspace"."""
    if region is not None:
        return f"_{region_file_name(region)}"
    dx, dy, dz = offset
    return f"{dx:g}" if dx == dy and dz == 0 else f"{dx:g}_{dy:g}_{dz:g}"


def _zero_offset() -> Offset:
    return Offset((0.0, 0.0, 0.0))


@dataclass
class DoorScenario:
    """One configuration of Meta-World's door-open-v3 task.

    door_offset moves the whole door (and with it the handle, the goal site and the success target) from
    the nominal position (0.1, 0.95, 0.15). handle_offset moves the handle along the door leaf (x) and up
    (z) in the door's frame. door_angle is the hinge's initial angle (opening is negative). jitter is the
    half-width of the uniform per-episode noise on the door position and the hand's start, drawn from the
    episode seed: without it the env is deterministic and a success rate over seeds means nothing.
    """

    door_offset: Offset = field(default_factory=_zero_offset)  # door shift in m: "0.05" (dx = dy, dz = 0) or "dx,dy,dz"
    handle_offset: Offset = field(default_factory=_zero_offset)  # handle shift in m along the leaf (x), out (y), up (z)
    door_angle: float = 0.0  # hinge angle at reset in rad (opening is negative: -0.2 starts ajar)
    jitter: float = 0.01  # half-width in m of the per-episode noise on door position and hand start
    horizon: int = 150  # steps before an episode is truncated
    camera: str = "corner4"  # Meta-World camera the policy sees through
    image_size: int = 48  # side of the square policy image in pixels
    reward: Reward = "sparse"  # sparse: 1 on success; dense: Meta-World's shaped reward; progress: 1 on success, else half the way to it
    door_region: str | None = None  # "workspace" or "x0:x1,y0:y1,z0:z1" (m): each episode draws its door offset from it by its seed
    region_strata: int = 0  # with a region: 0 draws offsets uniformly over it; N over its N x N cells in turn by seed

    def __post_init__(self) -> None:
        self.door_offset = Offset(self.door_offset)
        self.handle_offset = Offset(self.handle_offset)

    @property
    def door_pos(self) -> np.ndarray:
        return np.asarray(NOMINAL_DOOR_POS) + np.asarray(self.door_offset)

    @property
    def region(self) -> OffsetRegion | None:
        return parse_region(self.door_region) if self.door_region is not None else None

    def episode_door_offset(self, seed: int | None, rng: np.random.Generator) -> np.ndarray:
        """The door offset of the episode reset with `seed`: door_offset, or with a region, a draw from it that
        depends on the seed alone (`rng`, the env's generator, only for a reset without a seed)."""
        if self.door_region is None:
            return np.asarray(self.door_offset, dtype=np.float64)
        if seed is None:
            return np.asarray(self.region.draw(rng))
        return np.asarray(self.region.draw_for_seed(seed, self.region_strata))

    def episode_door_pos(self, seed: int | None, rng: np.random.Generator) -> np.ndarray:
        """Where the door of the episode reset with `seed` stands: the nominal position, the episode's offset
        and the jitter, the first draw of `rng` (the env's generator, just seeded by `seed`)."""
        door = np.asarray(NOMINAL_DOOR_POS) + self.episode_door_offset(seed, rng)
        return door + np.append(rng.uniform(-self.jitter, self.jitter, 2), 0.0)

    def door_pos_of(self, seed: int) -> np.ndarray:
        """The door position of the episode with `seed`, without running it (what the DoorEnv's reset draws)."""
        from gymnasium.utils.seeding import np_random

        return self.episode_door_pos(seed, np_random(seed)[0])

    # What every scenario answers (a Meta-World task's too: TaskScenario), in the object's words.
    task = DOOR_TASK

    offset_key = "door_offset"  # what reports and logs call the offset

    @property
    def offset(self) -> Offset:
        return self.door_offset

    @property
    def region_spec(self) -> str | None:
        return self.door_region

    def episode_offset(self, seed: int) -> np.ndarray:
        return self.episode_door_offset(seed, None)

    def at(self, offset) -> "DoorScenario":
        """This scenario with the door fixed at `offset` (no region)."""
        return dataclasses.replace(self.plain(), door_offset=Offset(offset), door_region=None)

    def with_region(self, region: str) -> "DoorScenario":
        return dataclasses.replace(self.plain(), door_region=region)

    @property
    def name(self) -> str:
        return f"door region {self.door_region}" if self.door_region is not None else f"door {tuple(self.door_offset)}"

    @property
    def dir_name(self) -> str:
        return f"door{offset_file_name(self.door_offset, self.door_region)}"

    def describe_failure(self, seed: int) -> str:
        return f"did not open the door at {np.round(self.door_pos_of(seed), 3).tolist()} (seed {seed})"

    @property
    def return_bounds(self) -> tuple[float, float] | None:
        """One episode's lowest and highest return, where known: the sparse reward pays 1 once, on the success
        that ends the episode (racing in EPG relies on it), the progress one at most 1 in all; the dense one has
        no such bound."""
        return None if self.reward == "dense" else (0.0, 1.0)

    def to_dict(self) -> dict:
        """Only the scenario's own fields, also when called on a subclass (see `plain`)."""
        return {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(DoorScenario)}

    def plain(self) -> "DoorScenario":
        """The plain DoorScenario of a subclass: a CLI's scenario with its own defaults, or the LeRobot env
        config (LeRobot keeps an env's flags flat under --env.*). Env workers then unpickle no CLI module."""
        return DoorScenario(**self.to_dict())

    def validate(self) -> "DoorScenario":
        """Raise ScenarioError naming the violated limit; return self so calls chain."""
        check_episode_settings(self)
        check_region_strata(self)
        if self.door_region is not None:
            self._check_region()
        dx, dy, dz = self.door_offset
        for axis, value, (low, high) in zip("xyz", self.door_offset, WORKSPACE_RANGES, strict=True):
            if not low <= value <= high:
                raise ScenarioError(
                    f"door_offset {axis} = {value} m is outside the Sawyer's door workspace [{low}, {high}] m "
                    "(where the scripted expert can still open the door)"
                )
        if dx + dy < DOOR_OFFSET_MIN_XY_SUM:
            raise ScenarioError(
                f"door_offset x + y = {dx + dy:.3f} m is below {DOOR_OFFSET_MIN_XY_SUM} m: the door stands so close on "
                "the robot's left that the opening leaf runs into the arm"
            )
        hx, hy, hz = self.handle_offset
        if hy != 0.0:
            raise ScenarioError("handle_offset y must be 0: the handle stays mounted on the door leaf")
        if not HANDLE_OFFSET_X_RANGE[0] <= hx <= HANDLE_OFFSET_X_RANGE[1]:
            raise ScenarioError(f"handle_offset x = {hx} m is outside {HANDLE_OFFSET_X_RANGE} m (the door leaf)")
        if not HANDLE_OFFSET_Z_RANGE[0] <= hz <= HANDLE_OFFSET_Z_RANGE[1]:
            raise ScenarioError(f"handle_offset z = {hz} m is outside {HANDLE_OFFSET_Z_RANGE} m (the door leaf)")
        if not HINGE_RANGE[0] <= self.door_angle <= HINGE_RANGE[1]:
            raise ScenarioError(f"door_angle {self.door_angle} rad is outside the hinge range {HINGE_RANGE}")
        if self._succeeds_at_angle(self.door_angle):
            raise ScenarioError(f"door_angle {self.door_angle} rad already satisfies the success test: nothing left to learn")
        self._check_reach()
        return self

    def _check_region(self) -> None:
        """The whole region inside the workspace, with room left by x + y >= the limit, and every corner
        reachable with this scenario's handle and angle."""
        region = self.region
        for axis, lo, hi, (low, high) in zip("xyz", region.low, region.high, WORKSPACE_RANGES, strict=True):
            if lo < low or hi > high:
                raise ScenarioError(
                    f"door_region {self.door_region!r}: {axis} range [{lo}, {hi}] m leaves the Sawyer's door workspace "
                    f"[{low}, {high}] m (where the scripted expert can still open the door)"
                )
        if region.high[0] + region.high[1] < DOOR_OFFSET_MIN_XY_SUM:
            raise ScenarioError(
                f"door_region {self.door_region!r} lies wholly where x + y < {DOOR_OFFSET_MIN_XY_SUM} m: the opening leaf "
                "would run into the arm"
            )
        for corner in region.corners():
            if corner[0] + corner[1] >= DOOR_OFFSET_MIN_XY_SUM:
                dataclasses.replace(self.plain(), door_offset=Offset(corner), door_region=None)._check_reach()

    def handle_pos(self, angle: float, door_pos: np.ndarray | None = None) -> np.ndarray:
        """World position of the handle grip at hinge angle `angle` (rad)."""
        door = self.door_pos if door_pos is None else door_pos
        hinge = door + np.asarray(HINGE_FROM_DOOR)
        local = np.asarray(HANDLE_FROM_HINGE) + np.asarray(self.handle_offset)
        c, s = math.cos(angle), math.sin(angle)
        return hinge + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1], local[2]])

    def _succeeds_at_angle(self, angle: float) -> bool:
        target_x = self.door_pos[0] + TARGET_FROM_DOOR[0]
        return abs(self.handle_pos(angle)[0] - target_x) <= SUCCESS_TOLERANCE

    def _check_reach(self) -> None:
        """The hand must be able to get to the handle: its start position lies inside the mocap box."""
        low = np.asarray(MOCAP_LOW) + REACH_MARGIN + self.jitter
        high = np.asarray(MOCAP_HIGH) - REACH_MARGIN - self.jitter
        pos = self.handle_pos(self.door_angle)
        outside = (pos < low) | (pos > high)
        if outside.any():
            axis = "xyz"[int(np.argmax(outside))]
            raise ScenarioError(
                f"this scenario puts the handle at {np.round(pos, 3).tolist()}, outside the Sawyer's mocap "
                f"workspace on {axis}: [{low.round(3).tolist()}, {high.round(3).tolist()}] m (Meta-World's hand "
                f"box, less {REACH_MARGIN} m margin and the jitter)"
            )
        angles = np.linspace(self.door_angle, HINGE_RANGE[0], 201)
        if not any(self._succeeds_at_angle(float(a)) for a in angles):
            raise ScenarioError(
                f"with handle_offset {tuple(self.handle_offset)} the handle never reaches the success target "
                f"(|handle x - target x| <= {SUCCESS_TOLERANCE} m) within the hinge range {HINGE_RANGE}"
            )


def check_episode_settings(scenario) -> None:
    """What every scenario (the door's, a task's) checks alike: reward, camera, image size, horizon, jitter."""
    if scenario.reward not in ("sparse", "dense", "progress"):
        raise ScenarioError(f"reward must be 'sparse', 'dense' or 'progress', got {scenario.reward!r}")
    if scenario.camera not in CAMERAS:
        raise ScenarioError(f"camera {scenario.camera!r} is not one of {CAMERAS}")
    if not 16 <= scenario.image_size <= 256:
        raise ScenarioError(f"image_size {scenario.image_size} is outside [16, 256] pixels")
    if not 1 <= scenario.horizon <= 500:
        raise ScenarioError(f"horizon {scenario.horizon} is outside [1, 500] (Meta-World's max_path_length)")
    if not 0.0 <= scenario.jitter <= MAX_JITTER:
        raise ScenarioError(f"jitter {scenario.jitter} m is outside [0, {MAX_JITTER}] m")


def check_region_strata(scenario) -> None:
    if not 0 <= scenario.region_strata <= MAX_STRATA:
        raise ScenarioError(f"region_strata {scenario.region_strata} is outside [0, {MAX_STRATA}] (cells a side; 0: uniform draws)")
    if scenario.region_strata and scenario.region_spec is None:
        raise ScenarioError("--region_strata stratifies a region's draws: it needs a --door-region / --object-region")


def _plain(value):
    return [float(v) for v in value] if isinstance(value, tuple) else value


def register_draccus_codecs() -> None:
    """Let draccus read `--door_offset 0.05` and write offsets back as "dx,dy,dz"."""
    import draccus

    draccus.decode.register(Offset, lambda value, *_: Offset(value))
    draccus.encode.register(Offset, lambda value: ",".join(repr(float(v)) for v in value))
