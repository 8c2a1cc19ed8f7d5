"""What the laser has shown about each cell the map calls free: when a beam last crossed it
(seen free) and since when it has been hit (seen occupied).

Two questions are answered from it:

* Did this echo come from something that moved in? Its cell was seen free a moment ago
  (a beam went through it), so whatever is there now walked into free space. A still thing
  seen from a moving robot shows new faces, but beams never went through those: they were
  behind the faces seen before.
* Which unexpected obstacles stay? Cells hit in ``persist_hits`` scans over at least
  ``persist_s`` and not seen free since: a crate, a bin, a person standing in a door. A beam
  through such a cell clears it again.

The grid is the distance field's (same shape, resolution and origin). A beam marks free the
cells it crosses up to ``surface`` m short of its echo (the echo's own cell and its surface
neighbours are not evidence of free space); a beam without echo marks free up to its range.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from navigation.grid import Origin

SURFACE = 0.1  # m short of an echo that its beam still marks free


class EvidenceGrid:
    """Per cell: the time it was last seen free and since when it has been hit (-inf when
    not); updated once per scan, in time order (an earlier stamp starts afresh)."""

    def __init__(self, shape: tuple[int, int], resolution: float, origin: Origin) -> None:
        self.shape = shape
        self.resolution = float(resolution)
        self.origin = (float(origin[0]), float(origin[1]))
        self.clear()

    def clear(self) -> None:
        self.free_at = np.full(self.shape, -np.inf)  # s: a beam last crossed the cell
        self.hit_since = np.full(self.shape, np.inf)  # s: hit ever since (inf: not hit)
        self.hits = np.zeros(self.shape, np.int32)  # scans that hit it since hit_since
        self.stamp = -math.inf

    def matches(self, shape: tuple[int, int], resolution: float, origin: Origin) -> bool:
        return (tuple(shape) == self.shape and abs(resolution - self.resolution) < 1e-12
                and abs(origin[0] - self.origin[0]) < 1e-9
                and abs(origin[1] - self.origin[1]) < 1e-9)

    def cells(self, world: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rows, cols, inside) of world points (N, 2)."""
        world = np.asarray(world, np.float64).reshape(-1, 2)
        cols = np.floor((world[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        rows = np.floor((world[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        inside = (rows >= 0) & (rows < self.shape[0]) & (cols >= 0) & (cols < self.shape[1])
        return rows, cols, inside

    def seen_free(self, world: np.ndarray, since: float) -> np.ndarray:
        """bool (N,): the points' cells were crossed by a beam at or after ``since`` (s)."""
        rows, cols, inside = self.cells(world)
        result = np.zeros(len(rows), bool)
        result[inside] = self.free_at[rows[inside], cols[inside]] >= since
        return result

    def update(self, stamp: float, pose: tuple[float, float, float], ranges: np.ndarray,
               angle_min: float, angle_increment: float, range_max: float,
               unexpected: np.ndarray) -> None:
        """One scan from ``pose`` (x, y, theta) at ``stamp`` (s): the beams mark free what
        they cross; the ``unexpected`` echoes (bool per beam: echoes on free cells of the
        map) mark their cells hit."""
        if stamp < self.stamp:
            self.clear()
        self.stamp = stamp
        ranges = np.asarray(ranges, np.float64)
        _trace(self.free_at, self.hit_since, self.hits, float(stamp), float(pose[0]),
               float(pose[1]), float(pose[2]), ranges, float(angle_min),
               float(angle_increment), float(range_max), np.asarray(unexpected, np.bool_),
               self.resolution, self.origin[0], self.origin[1], SURFACE)

    def persistent(self, now: float, persist_s: float, persist_hits: int) -> np.ndarray:
        """bool grid: cells hit in at least ``persist_hits`` scans over at least
        ``persist_s`` s, and not seen free since."""
        return (self.hits >= persist_hits) & (now - self.hit_since >= persist_s)


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernel now."""
    grid = EvidenceGrid((20, 20), 0.1, (0.0, 0.0))
    grid.update(0.0, (1.0, 1.0, 0.0), np.array([0.5, 2.0]), -0.1, 0.2, 3.0,
                np.array([True, False]))


@numba.njit(cache=True)
def _trace(free_at, hit_since, hits, stamp, x, y, theta, ranges, angle_min, increment,
           range_max, unexpected, resolution, ox, oy, surface):
    h, w = free_at.shape
    for i in range(ranges.shape[0]):
        r = ranges[i]
        if not math.isfinite(r) or r <= 0.0:
            continue
        echo = r < range_max
        angle = theta + angle_min + i * increment
        c, s = math.cos(angle), math.sin(angle)
        free_to = r - surface if echo else r
        steps = int(free_to / (0.5 * resolution))
        last_r, last_c = -1, -1
        for k in range(steps + 1):
            d = k * 0.5 * resolution
            col = int(math.floor((x + c * d - ox) / resolution))
            row = int(math.floor((y + s * d - oy) / resolution))
            if row == last_r and col == last_c:
                continue
            last_r, last_c = row, col
            if row < 0 or row >= h or col < 0 or col >= w:
                break
            free_at[row, col] = stamp
            hits[row, col] = 0
            hit_since[row, col] = math.inf
        if echo and unexpected[i]:
            col = int(math.floor((x + c * r - ox) / resolution))
            row = int(math.floor((y + s * r - oy) / resolution))
            if 0 <= row < h and 0 <= col < w and free_at[row, col] < stamp:
                if hits[row, col] == 0:
                    hit_since[row, col] = stamp
                hits[row, col] += 1
