"""Which laser echoes the distance field already explains.

The field is impassable (inf) on and around the map's obstacles (within the planner's
inflation), so an echo that falls on an impassable cell comes from an obstacle the field
already keeps the robot clear of; an echo on a finite cell is something the map does not
hold (a person, a bin, a crate). VFF is about the second kind (paper, section 3.3:
"even with those not considered in the map"): counting the first kind too makes it take
over between every pair of mapped pillars, where Follow-Gradient's route is already clear.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from navigation.grid import Origin


def to_world(points: np.ndarray, pose: tuple[float, float, float]) -> np.ndarray:
    """(N, 2) robot-frame points (m) → world frame, for the robot at ``pose`` (x, y, theta)."""
    points = np.asarray(points, np.float64).reshape(-1, 2)
    x, y, theta = pose
    c, s = math.cos(theta), math.sin(theta)
    return np.column_stack((x + c * points[:, 0] - s * points[:, 1],
                            y + s * points[:, 0] + c * points[:, 1]))


def unexplained(points: np.ndarray, pose: tuple[float, float, float], field: np.ndarray,
                resolution: float, origin: Origin) -> np.ndarray:
    """bool (N,): the robot-frame echoes that lie on a finite cell of ``field`` (free space of
    the map: an obstacle the field does not know). Echoes outside the grid are explained (the
    map's border is solid)."""
    x, y, theta = pose
    return _on_finite_cells(np.ascontiguousarray(points, np.float64).reshape(-1, 2), float(x),
                            float(y), float(theta), field, float(resolution),
                            float(origin[0]), float(origin[1]))


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernel now, for a writable field and for a
    read-only one, as a message's buffer gives (numba compiles each apart)."""
    field = np.zeros((2, 2), np.float32)
    read_only = field.copy()
    read_only.flags.writeable = False
    for grid in (field, read_only):
        unexplained(np.array([[0.5, 0.5]]), (0.0, 0.0, 0.0), grid, 1.0, (0.0, 0.0))


@numba.njit(cache=True)
def _on_finite_cells(points, x, y, theta, field, resolution, origin_x, origin_y):
    """:func:`unexplained` as one loop (it runs on the motor path, with cold caches)."""
    c, s = math.cos(theta), math.sin(theta)
    h, w = field.shape
    result = np.zeros(points.shape[0], np.bool_)
    for i in range(points.shape[0]):
        wx = x + c * points[i, 0] - s * points[i, 1]
        wy = y + s * points[i, 0] + c * points[i, 1]
        col = np.floor((wx - origin_x) / resolution)  # a float: NaN is outside
        row = np.floor((wy - origin_y) / resolution)
        if 0 <= row < h and 0 <= col < w:
            result[i] = math.isfinite(field[int(row), int(col)])
    return result
