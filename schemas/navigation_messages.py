"""The navigation schemas' own messages: Build-Gradient's stimulus, Navigation's status and its
run trace. Keys come from :class:`jde_runtime.wire.keys.Keys` (``stimulus``, ``schema_status``,
``schema_trace``); units are metres, seconds and field units (metres to the goal)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from jde_runtime.wire.codec import COORD, COUNT, SPEED, STAMP, Message, checked_field, unpack_array

NAVIGATION_SCHEMA = "navigation"
"""The root schema: the operator's goals wake or modulate it; it serves the run trace."""

GRADIENT_STIMULUS = "gradient"
"""Build-Gradient's stimulus name (key ``stimulus/gradient``)."""

GRADIENT_STATUSES = ["ok", "unreachable", "goal_in_obstacle", "goal_outside_map",
                     "start_in_obstacle", "start_outside_map", "no_map"]


@dataclass(frozen=True)
class GradientField(Message):
    """Build-Gradient's stimulus: the distance field, its target part and the route."""

    goal_id: int = checked_field(**COUNT)
    status: str = checked_field(choices=GRADIENT_STATUSES)
    message: str = checked_field("", max_len=1000)
    goal_x: float = checked_field(0.0, **COORD)  # m
    goal_y: float = checked_field(0.0, **COORD)
    start_x: float = checked_field(0.0, **COORD)
    start_y: float = checked_field(0.0, **COORD)
    map_version: int = checked_field(0, **COUNT)
    resolution: float = checked_field(0.1, low=1e-4, high=100.0)  # m per cell
    origin_x: float = checked_field(0.0, **COORD)
    origin_y: float = checked_field(0.0, **COORD)
    width: int = checked_field(0, low=0, high=100_000)  # cells
    height: int = checked_field(0, low=0, high=100_000)
    field: bytes = checked_field(b"", max_len=400_000_000)  # <f4 height×width, inf = impassable
    target: bytes = checked_field(b"", max_len=400_000_000)  # <f4, m to the goal, inf = not reached
    route: bytes = checked_field(b"", max_len=10_000_000)  # <f4 N×2 world coordinates, m
    build_time_s: float = checked_field(0.0, low=0.0, high=1e6)  # s wall
    revision: int = checked_field(0, **COUNT)  # 0: built from the map; n: n-th update with the
    #                                            obstacles the laser found (SensedObstacles)
    sensed_cells: int = checked_field(0, **COUNT)  # cells the laser found, in this field
    MAX_BYTES = 1024 * 1024 * 1024

    def field_array(self) -> np.ndarray:
        return unpack_array(self.field, (self.height, self.width))

    def target_array(self) -> np.ndarray:
        return unpack_array(self.target, (self.height, self.width))

    def route_array(self) -> np.ndarray:
        return unpack_array(self.route, (len(self.route) // 8, 2))

    def check(self) -> None:
        cells = 4 * self.width * self.height
        for name in ("field", "target"):
            size = len(getattr(self, name))
            if (size or self.status == "ok") and size != cells:
                raise ValueError(f"{name} of {size} bytes does not match "
                                 f"{self.width}×{self.height} float32")
        if len(self.route) % 8:
            raise ValueError(f"route of {len(self.route)} bytes is not N×2 float32")


class NavigationPhase(StrEnum):
    """Where Navigation's current goal stands (NavigationStatus.phase)."""

    IDLE = "idle"
    """No goal (or goal id 0): nothing to do."""

    PLANNING = "planning"
    """The goal is being checked against the map and its distance field built; the robot
    is held still."""

    DRIVING = "driving"
    """The field is built: the drivers compete for the motors towards the goal."""

    ARRIVED = "arrived"
    """The robot came within ``proximity_threshold`` of the goal: the run ended well."""

    FAILED = "failed"
    """The run ended without arriving; the reason (a FailureReason) says why."""

    @property
    def done(self) -> bool:
        """The run has ended (arrived or failed)."""
        return self in (NavigationPhase.ARRIVED, NavigationPhase.FAILED)


class FailureReason(StrEnum):
    """Why a run failed (NavigationStatus.reason, RunTrace.reason); "" while it has not."""

    NONE = ""
    """Not failed."""
    UNREACHABLE = "unreachable"
    """The planner found no way from the robot to the goal."""
    GOAL_IN_OBSTACLE = "goal_in_obstacle"
    """The destination is on an occupied or unknown cell of the map."""
    GOAL_OUTSIDE_MAP = "goal_outside_map"
    """The destination is outside the map."""
    START_IN_OBSTACLE = "start_in_obstacle"
    """The robot stands on a cell the planner deems blocked."""
    START_OUTSIDE_MAP = "start_outside_map"
    """The robot is outside the map."""
    STUCK = "stuck"
    """The distance left did not fall for ``stuck_timeout_s`` (recovery included)."""
    TIMEOUT = "timeout"
    """Not reached within ``goal_timeout_s`` (or no field within ``plan_timeout_s``)."""
    NO_MAP = "no_map"
    """The map query got no reply."""
    CANCELLED = "cancelled"
    """The operator put Navigation to sleep (``jde-ctl cancel``)."""
    PREEMPTED = "preempted"
    """A newer goal replaced this one before it ended."""
    NO_POSE = "no_pose"
    """The robot's pose never came."""
    SIMULATOR_RESTARTED = "simulator_restarted"
    """The simulator process started again: its world began anew."""


class RunResult(StrEnum):
    """How a goal ended, for the operator (GoalResult.result): one per goal."""

    ARRIVED = "arrived"
    """The robot reached the goal."""
    FAILED = "failed"
    """Accepted, then failed; the FailureReason says why."""
    REJECTED = "rejected"
    """Never accepted: the destination is outside the map or in an obstacle, Navigation is
    not there, or it did not take the goal."""
    CANCELLED = "cancelled"
    """The operator cancelled it."""
    PREEMPTED = "preempted"
    """A newer goal replaced it."""


REJECTIONS = (FailureReason.GOAL_OUTSIDE_MAP, FailureReason.GOAL_IN_OBSTACLE)
"""Failures found before the goal is accepted: the goal itself is impossible."""


def run_result(phase: str, reason: str) -> RunResult:
    """The operator's result of a run that ended in ``phase`` with ``reason``."""
    if phase == NavigationPhase.ARRIVED:
        return RunResult.ARRIVED
    if reason in REJECTIONS:
        return RunResult.REJECTED
    if reason == FailureReason.CANCELLED:
        return RunResult.CANCELLED
    if reason == FailureReason.PREEMPTED:
        return RunResult.PREEMPTED
    return RunResult.FAILED


def goal_tag(goal: str) -> int:
    """The goal id the modulation carries for the goal named by uuid ``goal``: its first 36
    bits plus one (1..2^36, exact in the wire's floats, within the declared range). The
    schemas tell one goal's fields from the previous one's by it."""
    return int(goal[:9], 16) + 1


NAVIGATION_PHASES = [phase.value for phase in NavigationPhase]
FAILURE_REASONS = [reason.value for reason in FailureReason]
GOAL_UUID_CHARS = 32  # uuid4 as 32 lowercase hex digits


@dataclass(frozen=True)
class GoalRequest(Message):
    """The operator's goal, put on ``schema/navigation/goal`` right before the wake that
    carries it (goal_x, goal_y and goal_id, the tag the schemas tell fields apart by): it
    names the goal by a uuid4 that Navigation's status and result then carry."""

    goal: str = checked_field(max_len=GOAL_UUID_CHARS)  # uuid4, 32 hex digits
    goal_id: int = checked_field(**COUNT)  # the modulation's tag of this goal (goal_tag)
    goal_x: float = checked_field(0.0, **COORD)  # m
    goal_y: float = checked_field(0.0, **COORD)

    def check(self) -> None:
        if len(self.goal) != GOAL_UUID_CHARS or self.goal.strip("0123456789abcdef"):
            raise ValueError(f"goal {self.goal!r} is not a uuid4 in 32 hex digits")
        if self.goal_id != goal_tag(self.goal):
            raise ValueError(f"goal_id {self.goal_id} is not the tag of goal {self.goal}")


@dataclass(frozen=True)
class GoalResult(Message):
    """How one goal ended, published once by Navigation on ``schema/navigation/result``."""

    goal: str = checked_field("", max_len=GOAL_UUID_CHARS)  # "" when Navigation never heard
    #                                                         the request (it restarted)
    goal_id: int = checked_field(0, **COUNT)
    result: str = checked_field(RunResult.FAILED.value, choices=[r.value for r in RunResult])
    reason: str = checked_field("", choices=FAILURE_REASONS)
    message: str = checked_field("", max_len=1000)
    elapsed_s: float = checked_field(0.0, **STAMP)  # s sim time on the goal
    stamp: float = checked_field(0.0, **STAMP)  # s sim time of the outcome


@dataclass(frozen=True)
class NavigationStatus(Message):
    """Navigation's feedback, every iteration: its goal's phase, distance left, speed and the
    schema driving."""

    goal_id: int = checked_field(0, **COUNT)
    goal: str = checked_field("", max_len=GOAL_UUID_CHARS)  # the goal's uuid ("" unknown)
    accepted: bool = False  # the goal passed its checks (map, destination): it is run
    phase: str = checked_field("idle", choices=NAVIGATION_PHASES)
    reason: str = checked_field("", choices=FAILURE_REASONS)
    message: str = checked_field("", max_len=1000)
    goal_x: float = checked_field(0.0, **COORD)  # m
    goal_y: float = checked_field(0.0, **COORD)
    distance_left: float = checked_field(-1.0, low=-1.0, high=1e9)  # m, -1 = unknown
    speed: float = checked_field(0.0, **SPEED)  # m/s
    in_control: str = ""  # schema whose commands reach the motors
    stamp: float = checked_field(0.0, **STAMP)  # s, sim time
    elapsed_s: float = checked_field(0.0, **STAMP)  # s sim time since the goal was set
    route_m: float = checked_field(0.0, low=0.0, high=1e9)  # m, the reference route of the
    #                                                         goal's first field (0: none yet)


@dataclass(frozen=True)
class RunTrace(Message):
    """One navigation run: pose samples tagged with the schema in control, route and field."""

    goal_id: int = checked_field(0, **COUNT)
    phase: str = checked_field("idle", choices=NAVIGATION_PHASES)
    reason: str = ""
    controllers: list[str] = checked_field([], max_len=64)  # index → schema name
    # <f4 N×5: stamp s, x m, y m, speed m/s, controller index (-1 none)
    samples: bytes = checked_field(b"", max_len=200_000_000)
    gradient: GradientField | None = None
    # sample indices where a new simulation began (a discontinuity)
    breaks: list[int] = checked_field([], max_len=10_000, **COUNT)
    MAX_BYTES = 1024 * 1024 * 1024

    def samples_array(self) -> np.ndarray:
        return unpack_array(self.samples, (len(self.samples) // 20, 5))

    def check(self) -> None:
        if len(self.samples) % 20:
            raise ValueError(f"samples of {len(self.samples)} bytes are not N×5 float32")

TRACKS_STIMULUS = "movers"
"""The tracker's stimulus name (key ``stimulus/movers``)."""


@dataclass(frozen=True)
class TrackedObstacle(Message):
    """One tracked cluster of unexpected echoes (world frame)."""

    id: int = checked_field(0, **COUNT)
    x: float = checked_field(0.0, **COORD)  # m, estimated centre
    y: float = checked_field(0.0, **COORD)
    vx: float = checked_field(0.0, **SPEED)  # m/s
    vy: float = checked_field(0.0, **SPEED)
    radius: float = checked_field(0.3, low=0.0, high=10.0)  # m
    moving: bool = False  # its velocity is established and above the tracker's threshold


@dataclass(frozen=True)
class TrackedObstacles(Message):
    """The tracker's stimulus: what the laser sees that the map does not hold, with motion."""

    stamp: float = checked_field(0.0, **STAMP)  # s, of the scan
    seq: int = checked_field(0, **COUNT)  # the scan's seq
    obstacles: list[TrackedObstacle] = checked_field([], max_len=512)
    MAX_BYTES = 256 * 1024


SENSED_STIMULUS = "sensed"
"""The Obstacles schema's stimulus of static unexpected obstacles (key ``stimulus/sensed``)."""


@dataclass(frozen=True)
class SensedObstacles(Message):
    """Cells of the field's grid the laser keeps finding occupied though the map says free
    (persistently, not a mover): Build-Gradient puts them in the field when asked to."""

    stamp: float = checked_field(0.0, **STAMP)  # s
    width: int = checked_field(0, low=0, high=100_000)  # cells
    height: int = checked_field(0, low=0, high=100_000)
    resolution: float = checked_field(0.05, low=1e-4, high=100.0)  # m per cell
    origin_x: float = checked_field(0.0, **COORD)  # m
    origin_y: float = checked_field(0.0, **COORD)
    cells: bytes = checked_field(b"", max_len=8_000_000)  # <i4 flat indices (row · width + col)
    MAX_BYTES = 8 * 1024 * 1024

    def check(self) -> None:
        if len(self.cells) % 4:
            raise ValueError(f"cells of {len(self.cells)} bytes are not int32")

    def cell_array(self) -> np.ndarray:
        return np.frombuffer(self.cells, dtype="<i4").astype(np.int64)

    def mask(self) -> np.ndarray:
        """bool (height, width) of the cells."""
        mask = np.zeros(self.height * self.width, bool)
        cells = self.cell_array()
        mask[cells[(cells >= 0) & (cells < mask.size)]] = True
        return mask.reshape(self.height, self.width)
