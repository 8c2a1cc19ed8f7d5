"""The robot's body in its own frame: a disc of ``radius``, or a convex polygon (its corners
counter-clockwise round the centre of rotation, x ahead, y to the left, m).

What every user of the body needs from it: how far a robot-frame point is from the body's
edge (:func:`body_gap`, negative inside: the speed guard's test along its stopping arc, the
records' least clearance from a scan) and the body's reach in each direction
(:func:`extents`, :func:`outer_radius`). The description itself (``robot.footprint``) and
its checks are the robot's (``jde_runtime.config.robot_body``); here the corners are already a valid
polygon.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numba
import numpy as np

Corners = Sequence[Sequence[float]]
TURN_SCALES = (1.0, 0.7, 0.45, 0.25, 0.1)  # fractions of W tried, fastest first
TURN_SAMPLES = 8  # headings checked along the turn to standstill


@numba.njit(cache=True)
def body_gap(px: float, py: float, corners: np.ndarray, radius: float) -> float:
    """m from the robot-frame point (px, py) to the body's edge, negative inside it: the disc
    of ``radius`` when ``corners`` (K, 2) is empty, else that counter-clockwise convex
    polygon."""
    count = corners.shape[0]
    if count == 0:
        return math.hypot(px, py) - radius
    inside = -math.inf  # the largest signed distance to an edge's line (all < 0 inside)
    nearest = math.inf  # the distance to the nearest edge (segment)
    for k in range(count):
        ax, ay = corners[k, 0], corners[k, 1]
        bx, by = corners[(k + 1) % count, 0], corners[(k + 1) % count, 1]
        ex, ey = bx - ax, by - ay
        length = math.hypot(ex, ey)
        # Outward normal of a counter-clockwise edge: (ey, -ex) / length.
        inside = max(inside, ((px - ax) * ey - (py - ay) * ex) / length)
        t = min(max(((px - ax) * ex + (py - ay) * ey) / (length * length), 0.0), 1.0)
        nearest = min(nearest, math.hypot(px - ax - t * ex, py - ay - t * ey))
    return inside if inside <= 0.0 else nearest


@numba.njit(cache=True)
def _guarded_turn(points, w, corners, margin, reaction_s, decel):
    now = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        now[i] = body_gap(points[i, 0], points[i, 1], corners, 0.0)
    keep = min(margin, now.min()) - 1e-3
    reach = 0.0  # m, the farthest corner: it moves at most reach × the angle turned
    for k in range(corners.shape[0]):
        reach = max(reach, math.hypot(corners[k, 0], corners[k, 1]))
    for scale in TURN_SCALES:
        u = w * scale
        turn = abs(u) * reaction_s + u * u / (2.0 * decel)  # rad until standstill
        closest = math.inf
        for i in range(points.shape[0]):
            if not now[i] < keep + reach * turn + 1e-3:
                continue
            for k in range(1, TURN_SAMPLES + 1):
                heading = math.copysign(turn * k / TURN_SAMPLES, u)
                c, s = math.cos(heading), math.sin(heading)
                closest = min(closest, body_gap(c * points[i, 0] + s * points[i, 1],
                                                c * points[i, 1] - s * points[i, 0], corners,
                                                0.0))
        if closest >= keep:
            return u
    return 0.0


def guarded_turn(points: np.ndarray, w: float, corners: np.ndarray, margin: float,
                 reaction_s: float, decel: float) -> float:
    """The fastest turn in place ≤ |w| rad/s (its sign; at TURN_SCALES of it, then 0) whose
    rotation — ``w`` for ``reaction_s``, then braking at ``decel`` rad/s² — keeps the
    polygon's edge ``margin`` m from every robot-frame echo of ``points``, or no closer than
    the nearest is now. A disc turns freely (``corners`` empty); a rectangle's corners sweep
    its outer circle, into what the laser sees beside and behind it."""
    points = np.ascontiguousarray(points, np.float64).reshape(-1, 2)
    if not len(corners) or not len(points) or w == 0.0:
        return w
    return float(_guarded_turn(points, float(w), corners, float(margin), float(reaction_s),
                               float(decel)))


def as_corners(corners: Corners) -> np.ndarray:
    """The (K, 2) float64 array the kernels take (K = 0: the disc)."""
    return np.ascontiguousarray(np.asarray(corners, np.float64).reshape(-1, 2))


def outer_radius(corners: np.ndarray, radius: float) -> float:
    """m, the circle round the body: what it sweeps turning in place."""
    return float(np.hypot(corners[:, 0], corners[:, 1]).max()) if len(corners) else radius


def extents(corners: np.ndarray, radius: float) -> tuple[float, float, float]:
    """(front, back, half width) m from the centre: the body's box."""
    if not len(corners):
        return radius, radius, radius
    return (float(corners[:, 0].max()), float(-corners[:, 0].min()),
            float(np.abs(corners[:, 1]).max()))


@dataclass(frozen=True, eq=False)
class Footprint:
    """The body: ``radius`` (the disc) when ``corners`` is empty, else the polygon."""

    radius: float
    corners: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    @classmethod
    def of(cls, radius: float, corners: Corners = ()) -> Footprint:
        return cls(float(radius), as_corners(corners))

    def gaps(self, points: np.ndarray) -> np.ndarray:
        """m from each robot-frame point (N, 2) to the body's edge (negative inside): what
        :func:`body_gap` gives one point, for many at once (the records' clearance of every
        scan, without a kernel to compile)."""
        points = np.asarray(points, np.float64).reshape(-1, 2)
        if not len(self.corners):
            return np.hypot(points[:, 0], points[:, 1]) - self.radius
        a = self.corners[None, :, :]  # (1, K, 2)
        edge = np.roll(self.corners, -1, axis=0)[None, :, :] - a
        rel = points[:, None, :] - a  # (N, K, 2)
        length = np.hypot(edge[..., 0], edge[..., 1])
        outside = (rel[..., 0] * edge[..., 1] - rel[..., 1] * edge[..., 0]) / length
        t = np.clip((rel * edge).sum(axis=2) / (length * length), 0.0, 1.0)
        nearest = np.hypot(*(rel - t[..., None] * edge).transpose(2, 0, 1)).min(axis=1)
        inside = outside.max(axis=1)
        return np.where(inside <= 0.0, inside, nearest)

    def scan_clearance(self, ranges: np.ndarray, angle_min: float, increment: float,
                       range_max: float) -> float:
        """m from the body's edge to the nearest echo of a scan taken at the robot's centre
        (ranges at ``range_max`` are no echo); inf when there is none."""
        ranges = np.asarray(ranges, np.float64)
        hit = ranges < range_max
        if not hit.any():
            return math.inf
        if not len(self.corners):
            return float(ranges[hit].min()) - self.radius
        angles = angle_min + increment * np.flatnonzero(hit)
        points = np.column_stack((ranges[hit] * np.cos(angles), ranges[hit] * np.sin(angles)))
        return float(self.gaps(points).min())


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels now, not in the first iteration."""
    square = as_corners([[0.2, 0.2], [-0.2, 0.2], [-0.2, -0.2], [0.2, -0.2]])
    guarded_turn(np.array([[0.3, 0.1]]), 1.0, square, 0.05, 0.1, 6.0)
