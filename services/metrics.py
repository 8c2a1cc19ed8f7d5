"""Figures of one navigation run from the robot's poses and laser scans (pure, no Zenoh)."""

from __future__ import annotations

import math
from dataclasses import dataclass

IDLE_SOURCES = ("", "runtime")  # Pose.controller values that mean "no schema is driving"


@dataclass
class RunMetrics:
    """Accumulates poses (sim-time ordered) and scan minima of one run.

    Driving time is the sim time during which a schema's command was applied (the pose's
    controller is a schema name); ``vff_fraction`` is VFF's share of it. Clearance is the
    smallest laser range minus the robot radius, so it covers the laser's field of view.
    """

    robot_radius: float  # m
    path_length: float = 0.0  # m
    peak_speed: float = 0.0  # m/s, largest |v|
    driving_s: float = 0.0  # s, sim time
    vff_s: float = 0.0  # s, sim time
    min_range: float = math.inf  # m, smallest laser range seen
    collisions: int = 0  # total since the reset, from the last pose
    poses: int = 0
    _last: tuple[float, float, float, str] | None = None  # stamp, x, y, controller

    def add_pose(self, stamp: float, x: float, y: float, v: float, controller: str,
                 collisions: int) -> None:
        """One pose: stamp s (sim), x, y m, forward speed v m/s, the controller whose
        command was applied, collisions since the reset."""
        if self._last is not None:
            last_stamp, last_x, last_y, last_controller = self._last
            if stamp < last_stamp:  # out of order: keep the newer one
                return
            self.path_length += math.hypot(x - last_x, y - last_y)
            dt = stamp - last_stamp
            if last_controller not in IDLE_SOURCES:
                self.driving_s += dt
                if last_controller == "vff":
                    self.vff_s += dt
        self._last = (stamp, x, y, controller)
        self.peak_speed = max(self.peak_speed, abs(v))
        self.collisions = max(self.collisions, collisions)
        self.poses += 1

    def add_scan(self, min_range: float) -> None:
        """The smallest range of one scan, m."""
        self.min_range = min(self.min_range, min_range)

    @property
    def position(self) -> tuple[float, float] | None:
        return None if self._last is None else (self._last[1], self._last[2])

    def summary(self, time_s: float) -> dict[str, float | int | None]:
        """The record's figures for a run of ``time_s`` sim seconds (None = not measured)."""
        clearance = self.min_range - self.robot_radius if math.isfinite(self.min_range) else None
        return {
            "time_s": round(time_s, 3),
            "path_length_m": round(self.path_length, 3),
            "collisions": self.collisions,
            "min_clearance_m": None if clearance is None else round(clearance, 3),
            "mean_speed": round(self.path_length / time_s, 3) if time_s > 0 else 0.0,
            "peak_speed": round(self.peak_speed, 3),
            "vff_fraction": round(self.vff_s / self.driving_s, 3) if self.driving_s > 0 else 0.0,
        }
