"""Short-term memory of laser echoes that have left the laser's field of view.

The laser sees only ahead (180°), but VFF's security rectangle also covers the robot's sides
and back: without memory, an obstacle the robot turns away from vanishes at once, VFF stops
being READY and Follow-Gradient steers back into it (a livelock). The memory keeps, in the
world frame, the latest echo of each ``cell`` × ``cell`` m square for ``duration`` s of sim
time, and returns only those now OUTSIDE the field of view: inside it the current scan is
the truth (a mover that went away leaves no ghost there).

Remembered points are sparser than a scan's (one per cell), so each carries a weight: the
number of beams of angular step ``angle_increment`` that the cell would cover at its current
distance, which keeps VFF's repulsion from an obstacle continuous as it leaves the view.
"""

from __future__ import annotations

import math

import numpy as np


class EchoMemory:
    """World-frame echoes of the last ``duration`` s on a grid of ``cell`` m."""

    def __init__(self, duration: float, cell: float) -> None:
        if duration < 0 or cell <= 0:
            raise ValueError("need duration >= 0 s and cell > 0 m")
        self.duration = duration
        self.cell = cell
        self.clear()

    def clear(self) -> None:
        # One row per remembered cell: its key, when (s) and where (x, y m) it was last seen.
        self._keys = np.empty(0, np.int64)
        self._stamps = np.empty(0)
        self._xy = np.empty((0, 2))

    def add(self, stamp: float, pose: tuple[float, float, float], points: np.ndarray) -> None:
        """Remember robot-frame ``points`` (m) seen at ``stamp`` (s) from ``pose`` (x, y m,
        theta rad); forget what is older than ``duration`` (or from the future: a reset)."""
        x, y, theta = pose
        c, s = math.cos(theta), math.sin(theta)
        points = np.asarray(points, np.float64).reshape(-1, 2)
        world = np.column_stack((x + c * points[:, 0] - s * points[:, 1],
                                 y + s * points[:, 0] + c * points[:, 1]))
        ij = np.floor(world / self.cell).astype(np.int64)
        keys = (ij[:, 0] << 32) ^ (ij[:, 1] & 0xFFFFFFFF)  # one int per cell
        age = stamp - self._stamps
        keep = (age >= 0.0) & (age <= self.duration)
        # Newest first, so that np.unique's first occurrence is a cell's latest echo.
        all_keys = np.concatenate((keys[::-1], self._keys[keep][::-1]))
        all_stamps = np.concatenate((np.full(len(keys), float(stamp)),
                                     self._stamps[keep][::-1]))
        all_xy = np.concatenate((world[::-1], self._xy[keep][::-1]))
        self._keys, first = np.unique(all_keys, return_index=True)
        self._stamps, self._xy = all_stamps[first], all_xy[first]

    def out_of_view(self, pose: tuple[float, float, float], angle_min: float,
                    angle_max: float, angle_increment: float) -> tuple[np.ndarray, np.ndarray]:
        """(points (N, 2) robot frame m, weights (N,)) of the remembered echoes whose bearing
        from ``pose`` lies outside [angle_min, angle_max] (rad, robot frame)."""
        if not len(self._keys):
            return np.empty((0, 2)), np.empty(0)
        x, y, theta = pose
        c, s = math.cos(theta), math.sin(theta)
        dx, dy = self._xy[:, 0] - x, self._xy[:, 1] - y
        local = np.column_stack((c * dx + s * dy, -s * dx + c * dy))
        bearing = np.arctan2(local[:, 1], local[:, 0])
        half = 0.5 * abs(angle_increment)
        hidden = (bearing < angle_min - half) | (bearing > angle_max + half)
        local = local[hidden]
        distance = np.maximum(np.hypot(local[:, 0], local[:, 1]), self.cell)
        weights = self.cell / (distance * max(abs(angle_increment), 1e-6))
        return local, np.maximum(weights, 1.0)
