"""Direction recommended by the distance field: steepest descent within the vicinity."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np


class VicinityDirection(NamedTuple):
    direction: float  # rad, world frame (CCW from +x), robot cell centre → lowest cell
    value: float  # field value of the lowest cell
    cell: tuple[int, int]  # (row, col) of the lowest cell


def vicinity_direction(field: np.ndarray, row: int, col: int,
                       size: int) -> VicinityDirection | None:
    """Direction of steepest descent towards a cell of the ``size``×``size`` window (3 or 5)
    centred on (row, col): the cell with the largest drop of the field per cell of distance.

    Not simply the lowest cell (the paper's wording): a farther cell drops more just by
    being farther, so the lowest value favours the window's corners and the direction snaps
    to the diagonals, zigzagging along a corridor. When the robot's own cell is not finite
    (impassable) the lowest finite cell is taken. Returns None when no cell is lower than
    the robot's (the goal, or a local minimum) or none is finite. Ties go to the nearest
    cell (then scan order), so the direction is deterministic. Rows grow with y, so the
    direction is atan2(Δrow, Δcol) in the world frame.
    """
    if size not in (3, 5):
        raise ValueError("vicinity size must be 3 or 5")
    h, w = field.shape
    half = size // 2
    r0, r1 = max(0, row - half), min(h, row + half + 1)
    c0, c1 = max(0, col - half), min(w, col + half + 1)
    if r0 >= r1 or c0 >= c1:
        return None
    window = field[r0:r1, c0:c1].astype(np.float64)
    rows, cols = np.mgrid[r0:r1, c0:c1]
    distance = np.hypot(rows - row, cols - col)
    finite = np.isfinite(window)
    if not finite.any():
        return None
    inside_grid = 0 <= row < h and 0 <= col < w
    here = float(field[row, col]) if inside_grid else math.inf
    if math.isfinite(here):
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = np.where(finite & (distance > 0), (here - window) / distance, -np.inf)
        key = -slope
    else:
        key = np.where(finite, window, np.inf)
    order = np.lexsort((distance.ravel(), key.ravel()))
    best = order[0]
    br, bc = int(rows.ravel()[best]), int(cols.ravel()[best])
    if (br, bc) == (row, col) or not window.ravel()[best] < here:
        return None
    return VicinityDirection(math.atan2(br - row, bc - col), float(window.ravel()[best]), (br, bc))
