"""The robot's own messages: what a robot (the simulator, a ROS 2 robot) publishes and the
schemas read — laser scans, poses, collisions and the occupancy grid. Keys come from
:class:`jde_runtime.wire.keys.Keys` (``laser``, ``pose``, ``collision``, ``map``). Units:
metres, radians, seconds; ``stamp`` fields are simulator time in seconds. The framework never
imports this package: it moves these messages by key, not by type.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jde_runtime.wire.codec import (
    ANGLE,
    COORD,
    COUNT,
    SPEED,
    STAMP,
    Message,
    checked_field,
    unpack_array,
)


@dataclass(frozen=True)
class LaserScan(Message):
    stamp: float = checked_field(**STAMP)
    seq: int = checked_field(**COUNT)
    angle_min: float = checked_field(low=-7.0, high=7.0)  # rad, robot frame, 0 = ahead
    angle_increment: float = checked_field(low=-1.0, high=1.0)  # rad
    range_max: float = checked_field(low=0.0, high=1000.0)  # m
    count: int = checked_field(low=1, high=100_000)
    ranges: bytes = checked_field(max_len=400_000)  # <f4 × count, m; range_max = no echo
    x: float = checked_field(0.0, **COORD)  # m, robot pose at the scan (world frame)
    y: float = checked_field(0.0, **COORD)
    theta: float = checked_field(0.0, **ANGLE)
    MAX_BYTES = 512 * 1024

    def ranges_array(self) -> np.ndarray:
        """The ranges (m), read-only; unpacked once per message (its check, then each user)."""
        ranges = self.__dict__.get("_ranges")
        if ranges is None:
            ranges = unpack_array(self.ranges, (self.count,))
            object.__setattr__(self, "_ranges", ranges)  # a cache, not a field: frozen holds
        return ranges

    def check(self) -> None:
        ranges = self.ranges_array()  # ValueError when the bytes do not match the count
        top = self.range_max * (1.0 + 1e-6)  # range_max itself went through float32
        # A NaN makes min and max NaN, which fails both comparisons; ±inf fails one.
        if not (ranges.min() >= 0.0 and ranges.max() <= top):
            raise ValueError(f"ranges must be finite, in [0, range_max = {self.range_max}] m")


@dataclass(frozen=True)
class Pose(Message):
    stamp: float = checked_field(**STAMP)
    x: float = checked_field(0.0, **COORD)  # m, world frame
    y: float = checked_field(0.0, **COORD)
    theta: float = checked_field(0.0, **ANGLE)  # rad
    v: float = checked_field(0.0, **SPEED)  # m/s, forward speed in the robot frame
    w: float = checked_field(0.0, **SPEED)  # rad/s
    lateral: float = checked_field(0.0, **SPEED)  # m/s, sideways slip in the robot frame
    controller: str = ""  # source of the last motor command applied
    collisions: int = checked_field(0, **COUNT)  # total since the last reset


@dataclass(frozen=True)
class Collision(Message):
    stamp: float = checked_field(**STAMP)
    count: int = checked_field(**COUNT)  # total since the last reset
    x: float = checked_field(0.0, **COORD)  # m, contact point
    y: float = checked_field(0.0, **COORD)
    other: str = ""  # "wall", "mover:<name>" or "intruder"


@dataclass(frozen=True)
class OccupancyGrid(Message):
    """Row 0 is the BOTTOM of the map (y = origin_y), unlike the image files."""

    name: str = checked_field(max_len=1000)
    version: int = checked_field(**COUNT)
    resolution: float = checked_field(low=1e-4, high=100.0)  # m per cell
    width: int = checked_field(low=1, high=100_000)  # cells (columns)
    height: int = checked_field(low=1, high=100_000)  # cells (rows)
    cells: bytes = checked_field(max_len=200_000_000)  # u1 H×W: 0 free, 1 occupied, 2 unknown
    origin_x: float = checked_field(0.0, **COORD)  # m, world position of cell (0, 0)'s
    origin_y: float = checked_field(0.0, **COORD)  #    lower-left corner
    MAX_BYTES = 256 * 1024 * 1024

    def cells_array(self) -> np.ndarray:
        return unpack_array(self.cells, (self.height, self.width), "u1")

    def check(self) -> None:
        if len(self.cells) != self.width * self.height:
            raise ValueError(f"{len(self.cells)} cells do not match {self.width}×{self.height}")
