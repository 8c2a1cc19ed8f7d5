"""Scripted moving obstacles: a circle or a box following waypoints at a constant speed."""

from __future__ import annotations

import bisect
import math

import numpy as np

from jde_runtime.wire.codec import MAX_COORD
from simulator.sim_messages import MoverSpec

MAX_MOVER_SIZE = 100.0  # m, as MoverSpec's wire bound
MAX_MOVER_SPEED = 20.0  # m/s


def check_mover(spec: MoverSpec) -> None:
    """Raise ValueError unless ``spec`` describes a usable mover."""
    label = spec.name or "mover"
    expected = 1 if spec.shape == "circle" else 2
    if len(spec.size) != expected or not all(0 < value <= MAX_MOVER_SIZE
                                                 for value in spec.size):
        what = "[radius]" if spec.shape == "circle" else "[length, width]"
        raise ValueError(f"{label}: size must be {what} with values in (0, "
                         f"{MAX_MOVER_SIZE:g}] m, got {spec.size}")
    if not spec.path:
        raise ValueError(f"{label}: path needs at least one waypoint")
    for point in spec.path:
        if len(point) != 2:
            raise ValueError(f"{label}: waypoint {point} is not [x, y]")
        if not all(math.isfinite(value) and abs(value) <= MAX_COORD for value in point):
            raise ValueError(f"{label}: waypoint {point} is not within ±{MAX_COORD:g} m")
    if not (math.isfinite(spec.speed) and 0.0 <= spec.speed <= MAX_MOVER_SPEED):
        raise ValueError(f"{label}: speed must be in [0, {MAX_MOVER_SPEED:g}] m/s, "
                         f"got {spec.speed}")


class MoverPath:
    """Position along a polyline at a constant speed.

    ``loop`` closes the polyline (last waypoint → first), so a two-point path goes back and
    forth forever; otherwise the mover stops at the last waypoint. Heading (rad) is the
    direction of the current segment, which orients a box mover.
    """

    def __init__(self, path: list[list[float]], speed: float, loop: bool) -> None:
        points = np.asarray(path, dtype=np.float64).reshape(-1, 2)
        if loop and len(points) > 1:
            points = np.vstack([points, points[:1]])
        self.points = points
        self.speed = float(speed)  # m/s
        self.loop = loop and len(points) > 1
        segments = np.diff(points, axis=0)
        self.lengths = np.hypot(segments[:, 0], segments[:, 1]) if len(points) > 1 else np.zeros(0)
        self.cumulative = np.concatenate([[0.0], np.cumsum(self.lengths)])
        self.total = float(self.cumulative[-1])
        # Plain floats for at(): it runs for every mover at every physics step (twice), and
        # numpy's per-call overhead on scalars made it most of a step with 20 movers.
        self._xy = [(float(x), float(y)) for x, y in points]
        self._lengths = [float(length) for length in self.lengths]
        self._cumulative = [float(c) for c in self.cumulative]
        self._headings = [self._heading(i) for i in range(max(1, len(self._lengths)))]

    def at(self, t: float) -> tuple[float, float, float]:
        """(x m, y m, heading rad) at sim time ``t`` s after the start."""
        if self.total <= 0.0 or self.speed <= 0.0:
            return self._xy[0][0], self._xy[0][1], self._headings[0]
        s = self.speed * t
        s = s % self.total if self.loop else min(s, self.total)
        index = bisect.bisect_right(self._cumulative, s) - 1
        index = min(max(index, 0), len(self._lengths) - 1)
        length = self._lengths[index]
        fraction = (s - self._cumulative[index]) / length if length > 0 else 0.0
        (x0, y0), (x1, y1) = self._xy[index], self._xy[index + 1]
        return x0 + (x1 - x0) * fraction, y0 + (y1 - y0) * fraction, self._headings[index]

    def _heading(self, index: int) -> float:
        for i in range(index, len(self.lengths)):
            if self.lengths[i] > 0:
                delta = self.points[i + 1] - self.points[i]
                return math.atan2(delta[1], delta[0])
        return 0.0
