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

import numba
import numpy as np


class EchoMemory:
    """World-frame echoes of the last ``duration`` s on a grid of ``cell`` m."""

    def __init__(self, duration: float, cell: float) -> None:
        if duration < 0 or cell <= 0:
            raise ValueError("need duration >= 0 s and cell > 0 m")
        self.duration = float(duration)
        self.cell = float(cell)
        self.clear()

    def clear(self) -> None:
        # One row per remembered cell: its key, when (s) and where (x, y m) it was last seen.
        self._keys = np.empty(0, np.int64)
        self._stamps = np.empty(0)
        self._xy = np.empty((0, 2))

    def add(self, stamp: float, pose: tuple[float, float, float], points: np.ndarray,
            within: float = math.inf) -> None:
        """Remember the robot-frame ``points`` (m) closer than ``within`` m, seen at ``stamp``
        (s) from ``pose`` (x, y m, theta rad); forget what is older than ``duration`` (or
        from the future: a reset)."""
        x, y, theta = pose
        self._keys, self._stamps, self._xy = _remember(
            self._keys, self._stamps, self._xy, float(stamp), float(x), float(y), float(theta),
            np.ascontiguousarray(points, np.float64).reshape(-1, 2), float(within), self.cell,
            self.duration)

    def out_of_view(self, pose: tuple[float, float, float], angle_min: float,
                    angle_max: float, angle_increment: float) -> tuple[np.ndarray, np.ndarray]:
        """(points (N, 2) robot frame m, weights (N,)) of the remembered echoes whose bearing
        from ``pose`` lies outside [angle_min, angle_max] (rad, robot frame)."""
        x, y, theta = pose
        return _hidden(self._xy, float(x), float(y), float(theta), float(angle_min),
                       float(angle_max), float(angle_increment), self.cell)


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels now, not in the first iteration."""
    memory = EchoMemory(1.0, 0.05)
    memory.add(0.0, (0.0, 0.0, 0.0), np.array([[1.0, 0.0], [-1.0, 0.0]]))
    memory.out_of_view((0.0, 0.0, 0.0), -1.0, 1.0, 0.1)


# Loops rather than numpy expressions: this runs on the motor path at every scan, with cold
# caches (see navigation.virtual_force_field's kernels).

@numba.njit(cache=True)
def _remember(keys, stamps, xy, stamp, x, y, theta, points, within, cell, duration):
    """The memory's rows (keys, stamps, xy) after adding ``points``: one row per cell, its
    latest echo, sorted by key (as np.unique of the newest-first rows)."""
    c, s = math.cos(theta), math.sin(theta)
    rows = points.shape[0] + keys.size
    all_keys, all_stamps = np.empty(rows, np.int64), np.empty(rows)
    all_xy = np.empty((rows, 2))
    k = 0
    for i in range(points.shape[0] - 1, -1, -1):  # newest first: the scan's, last beam first
        px, py = points[i, 0], points[i, 1]
        if not math.hypot(px, py) < within:
            continue
        wx, wy = x + c * px - s * py, y + s * px + c * py
        col, row = np.int64(math.floor(wx / cell)), np.int64(math.floor(wy / cell))
        all_keys[k] = (col << 32) ^ (row & 0xFFFFFFFF)  # one int per cell
        all_stamps[k], all_xy[k, 0], all_xy[k, 1] = stamp, wx, wy
        k += 1
    for i in range(keys.size - 1, -1, -1):
        age = stamp - stamps[i]
        if 0.0 <= age <= duration:
            all_keys[k], all_stamps[k] = keys[i], stamps[i]
            all_xy[k, 0], all_xy[k, 1] = xy[i, 0], xy[i, 1]
            k += 1
    order = np.argsort(all_keys[:k], kind="mergesort")  # stable: a cell's newest row first
    first = np.zeros(k, np.bool_)
    for j in range(k):
        first[j] = j == 0 or all_keys[order[j]] != all_keys[order[j - 1]]
    chosen = order[first]
    return all_keys[chosen], all_stamps[chosen], all_xy[chosen]


@numba.njit(cache=True)
def _hidden(xy, x, y, theta, angle_min, angle_max, angle_increment, cell):
    """Robot-frame points and weights of the rows of ``xy`` outside the laser's view."""
    c, s = math.cos(theta), math.sin(theta)
    half = 0.5 * abs(angle_increment)
    step = max(abs(angle_increment), 1e-6)
    local, weights = np.empty_like(xy), np.empty(xy.shape[0])
    k = 0
    for i in range(xy.shape[0]):
        dx, dy = xy[i, 0] - x, xy[i, 1] - y
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        bearing = math.atan2(ly, lx)
        if bearing < angle_min - half or bearing > angle_max + half:
            local[k, 0], local[k, 1] = lx, ly
            weights[k] = max(cell / (max(math.hypot(lx, ly), cell) * step), 1.0)
            k += 1
    return local[:k], weights[:k]
