"""The navigation schemas' own messages: Build-Gradient's stimulus, Navigation's status and its
run trace. Keys come from :class:`jde_runtime.wire.keys.Keys` (``stimulus``, ``schema_status``,
``schema_trace``); units are metres, seconds and field units (metres to the goal)."""

from __future__ import annotations

from dataclasses import dataclass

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


NAVIGATION_PHASES = ["idle", "planning", "driving", "arrived", "failed"]
FAILURE_REASONS = ["", "unreachable", "goal_in_obstacle", "goal_outside_map",
                   "start_in_obstacle", "stuck", "timeout", "no_map", "cancelled", "no_pose",
                   "start_outside_map", "simulator_restarted"]


@dataclass(frozen=True)
class NavigationStatus(Message):
    goal_id: int = checked_field(0, **COUNT)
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
