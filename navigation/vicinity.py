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
    found, br, bc, value = _steepest(field, row, col, size // 2)
    if not found:
        return None
    return VicinityDirection(math.atan2(br - row, bc - col), value, (br, bc))


def warm_up() -> None:
    """Kept for the callers that warm their kernels up at start: this one is plain Python."""
    vicinity_direction(np.arange(25, dtype=np.float32).reshape(5, 5), 2, 2, 5)


def _steepest(field: np.ndarray, row: int, col: int,
              half: int) -> tuple[bool, int, int, float]:
    """(found, row, col, value) of :func:`vicinity_direction`'s cell: a plain loop over at
    most 25 cells (tens of microseconds). Not numba: the driver schemas would load the JIT
    (and scipy with it), about 100 MB of memory per process, for this loop alone; nor numpy,
    whose version allocates a dozen small arrays per call."""
    h, w = field.shape
    inside_grid = 0 <= row < h and 0 <= col < w
    here = float(field[row, col]) if inside_grid else math.inf
    descend = math.isfinite(here)
    best_key, best_distance, best_r, best_c = math.inf, math.inf, -1, -1
    window = field[max(0, row - half):min(h, row + half + 1),
                   max(0, col - half):min(w, col + half + 1)].tolist()
    for i, values in enumerate(window):
        r = max(0, row - half) + i
        for j, value in enumerate(values):
            c = max(0, col - half) + j
            if not math.isfinite(value):
                continue
            distance = math.hypot(r - row, c - col)
            if descend:
                if distance == 0.0:
                    continue
                key = (value - here) / distance  # −slope: the steepest drop first
            else:
                key = value
            if key < best_key or (key == best_key and distance < best_distance):
                best_key, best_distance, best_r, best_c = key, distance, r, c
    if best_r < 0 or (best_r == row and best_c == col):
        return False, -1, -1, math.inf
    value = float(field[best_r, best_c])
    if not value < here:
        return False, -1, -1, math.inf
    return True, best_r, best_c, value
