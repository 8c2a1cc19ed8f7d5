"""A 2-D laser range finder: grid raycasting (DDA) plus analytic circles and boxes.

Walls are the solid cells of the occupancy grid (occupied or unknown; outside the map counts
as solid, as for the physics). Moving obstacles are exact shapes: circles ``(x, y, r)`` and
oriented boxes ``(x, y, half_length, half_width, angle)``. Ranges are measured from the robot
centre; a beam without an echo reads ``range_max``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from scipy import ndimage


@dataclass(frozen=True)
class LaserParams:
    beams: int = 180
    fov_deg: float = 180.0  # deg, centred on the robot's heading
    range_max: float = 8.0  # m
    noise: float = 0.0  # m, std of the Gaussian range noise (echoes only)

    def __post_init__(self) -> None:
        if not 1 <= self.beams <= 100_000:
            raise ValueError(f"laser beams must be in [1, 100000], got {self.beams}")
        if not 0.0 < self.fov_deg <= 360.0:
            raise ValueError(f"laser field of view must be in (0, 360] deg, got {self.fov_deg}")
        if not self.range_max > 0.0:
            raise ValueError(f"laser range must be > 0 m, got {self.range_max}")
        if not self.noise >= 0.0:
            raise ValueError(f"laser noise must be >= 0 m, got {self.noise}")

    @property
    def angle_min(self) -> float:
        """rad, robot frame, first beam (rightmost)."""
        return -math.radians(self.fov_deg) / 2.0 if self.beams > 1 else 0.0

    @property
    def angle_increment(self) -> float:
        """rad between beams; a full circle does not repeat its first beam."""
        if self.beams == 1:
            return 0.0
        fov = math.radians(self.fov_deg)
        return fov / self.beams if self.fov_deg >= 360.0 else fov / (self.beams - 1)

    def angles(self) -> np.ndarray:
        return self.angle_min + self.angle_increment * np.arange(self.beams, dtype=np.float64)


JUMP_MIN = 3.0  # cells of clearance above which a beam leaps instead of stepping cells
SQRT2 = math.sqrt(2.0)


def clearance_grid(solid: np.ndarray) -> np.ndarray:
    """Distance (cells, float32) from each cell centre to the nearest solid cell centre, on
    the grid padded with one solid cell all round (outside the map is solid)."""
    padded = np.ones((solid.shape[0] + 2, solid.shape[1] + 2), dtype=bool)
    padded[1:-1, 1:-1] = solid
    return ndimage.distance_transform_edt(~padded).astype(np.float32)


@numba.njit(cache=True, inline="always")
def _axis_start(direction: float, position: float, cell: int,
                resolution: float) -> tuple[int, float, float]:
    """Amanatides-Woo set-up along one axis: (cell step, m to the first cell boundary, m
    between boundaries) for a ray component ``direction`` from grid ``position`` in ``cell``."""
    if direction > 0.0:
        return 1, (cell + 1 - position) * resolution / direction, resolution / direction
    if direction < 0.0:
        return -1, (position - cell) * resolution / -direction, resolution / -direction
    return 0, 1e30, 1e30


@numba.njit(cache=True)
def _grid_hit(clearance: np.ndarray, resolution: float, origin_x: float, origin_y: float,
              x: float, y: float, dx: float, dy: float, range_max: float) -> float:
    """Distance (m) along the unit ray (dx, dy) to the first solid cell, or range_max.

    Exact Amanatides-Woo cell traversal near obstacles; in open space the beam leaps by the
    clearance (a point within √2/2 of a cell centre is at least clearance - √2 cells from any
    solid point), so long free beams cost a few leaps rather than one step per cell.
    ``clearance`` comes from :func:`clearance_grid` (row/col offset by the padding).
    """
    height, width = clearance.shape
    t = 0.0
    while True:
        gx = (x + dx * t - origin_x) / resolution + 1.0
        gy = (y + dy * t - origin_y) / resolution + 1.0
        col = int(math.floor(gx))
        row = int(math.floor(gy))
        if col < 0 or col >= width or row < 0 or row >= height or clearance[row, col] == 0.0:
            return t
        d = clearance[row, col]
        if d > JUMP_MIN:
            t += (d - SQRT2) * resolution
            if t >= range_max:
                return range_max
            continue
        step_c, t_max_c, t_delta_c = _axis_start(dx, gx, col, resolution)
        step_r, t_max_r, t_delta_r = _axis_start(dy, gy, row, resolution)
        t_max_c += t
        t_max_r += t
        while True:
            if t_max_c < t_max_r:
                t_cell = t_max_c
                col += step_c
                t_max_c += t_delta_c
            else:
                t_cell = t_max_r
                row += step_r
                t_max_r += t_delta_r
            if t_cell >= range_max:
                return range_max
            if col < 0 or col >= width or row < 0 or row >= height:
                return t_cell
            d = clearance[row, col]
            if d == 0.0:
                return t_cell
            if d > JUMP_MIN:
                # The entry point lies on this cell's boundary, within √2/2 of its centre.
                t = t_cell + (d - SQRT2) * resolution
                if t >= range_max:
                    return range_max
                break


@numba.njit(cache=True)
def _circle_hit(x: float, y: float, dx: float, dy: float, cx: float, cy: float,
                r: float) -> float:
    """Distance along the unit ray to the circle, inf when missed (0 from inside)."""
    ox = x - cx
    oy = y - cy
    c = ox * ox + oy * oy - r * r
    if c <= 0.0:
        return 0.0
    b = ox * dx + oy * dy
    if b >= 0.0:
        return math.inf
    disc = b * b - c
    if disc < 0.0:
        return math.inf
    return -b - math.sqrt(disc)


@numba.njit(cache=True)
def _box_hit(x: float, y: float, dx: float, dy: float, bx: float, by: float, half_l: float,
             half_w: float, angle: float) -> float:
    """Distance along the unit ray to the oriented box (slab method), inf when missed."""
    ca = math.cos(angle)
    sa = math.sin(angle)
    px = (x - bx) * ca + (y - by) * sa
    py = -(x - bx) * sa + (y - by) * ca
    qx = dx * ca + dy * sa
    qy = -dx * sa + dy * ca
    t_near = -math.inf
    t_far = math.inf
    for p, q, half in ((px, qx, half_l), (py, qy, half_w)):
        if q == 0.0:
            if p < -half or p > half:
                return math.inf
        else:
            t1 = (-half - p) / q
            t2 = (half - p) / q
            if t1 > t2:
                t1, t2 = t2, t1
            t_near = max(t_near, t1)
            t_far = min(t_far, t2)
    if t_near > t_far or t_far < 0.0:
        return math.inf
    return max(t_near, 0.0)


@numba.njit(cache=True)
def cast_scan(clearance: np.ndarray, resolution: float, origin_x: float, origin_y: float,
              x: float, y: float, theta: float, angles: np.ndarray, range_max: float,
              circles: np.ndarray, boxes: np.ndarray, out: np.ndarray) -> None:
    """Fill ``out`` (float32, one per beam) with the ranges (m) seen from (x, y, theta).

    ``angles`` rad in the robot frame; ``circles`` (N, 3) and ``boxes`` (M, 5) as in the
    module docstring; ``clearance`` from :func:`clearance_grid` (row 0 at the bottom).
    """
    for i in range(angles.shape[0]):
        a = theta + angles[i]
        dx = math.cos(a)
        dy = math.sin(a)
        best = _grid_hit(clearance, resolution, origin_x, origin_y, x, y, dx, dy, range_max)
        for k in range(circles.shape[0]):
            t = _circle_hit(x, y, dx, dy, circles[k, 0], circles[k, 1], circles[k, 2])
            if t < best:
                best = t
        for k in range(boxes.shape[0]):
            t = _box_hit(x, y, dx, dy, boxes[k, 0], boxes[k, 1], boxes[k, 2], boxes[k, 3],
                         boxes[k, 4])
            if t < best:
                best = t
        out[i] = best


class Laser:
    """A laser mounted at the robot centre, reading one occupancy grid."""

    def __init__(self, params: LaserParams, solid: np.ndarray, resolution: float,
                 origin: tuple[float, float], rng: np.random.Generator | None = None) -> None:
        self.params = params
        self._clearance = clearance_grid(np.asarray(solid, dtype=bool))
        self._resolution = float(resolution)
        self._origin = (float(origin[0]), float(origin[1]))
        self._angles = params.angles()
        self._rng = rng if rng is not None else np.random.default_rng()

    def scan(self, x: float, y: float, theta: float, circles: np.ndarray,
             boxes: np.ndarray) -> np.ndarray:
        """Ranges (m, float32) for the robot at (x m, y m, theta rad)."""
        out = np.empty(self.params.beams, dtype=np.float32)
        range_max = self.params.range_max
        cast_scan(self._clearance, self._resolution, self._origin[0], self._origin[1], x, y, theta,
                  self._angles, range_max, circles, boxes, out)
        if self.params.noise > 0.0:
            echo = out < range_max
            noisy = out + self._rng.normal(0.0, self.params.noise, out.shape).astype(np.float32)
            out = np.where(echo, np.clip(noisy, 0.0, np.nextafter(np.float32(range_max),
                                                                  np.float32(0))), out)
        return out


def warm_up() -> None:
    """Compile (or load from numba's cache) the ray casting now, not at the first scan (a
    fork server calls it once for every simulator it starts)."""
    laser = Laser(LaserParams(beams=2), np.zeros((4, 4), bool), 1.0, (0.0, 0.0))
    laser.scan(2.0, 2.0, 0.0, np.zeros((1, 3)), np.zeros((1, 5)))
