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
    world = to_world(points, pose)
    cols = np.floor((world[:, 0] - origin[0]) / resolution).astype(np.int64)
    rows = np.floor((world[:, 1] - origin[1]) / resolution).astype(np.int64)
    h, w = field.shape
    inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    result = np.zeros(len(world), bool)
    result[inside] = np.isfinite(field[rows[inside], cols[inside]])
    return result
