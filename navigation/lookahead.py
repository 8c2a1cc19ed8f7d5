"""A point ahead on the distance field: where steepest descent from the robot's cell leads
after ``distance`` metres.

The paper's Follow-Gradient steers towards the lowest cell of a 5×5 vicinity; a wider
vicinity lets the robot react sooner (its section 4.3, Fig. 7). On a fine grid (0.025 m in
the BARN worlds, 0.05 m on the office map) 5 cells are 0.1–0.25 m: the robot sees a turn
when it is already in it. Walking the descent for a distance that grows with the speed and
aiming at where it ends (a carrot on the field's own path) generalises the vicinity to
metres: the robot turns before the corner and slows for it (the turn left in the walked
path bounds the speed through it). With ``distance`` of 2 cells it is the 5×5 vicinity.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from navigation.grid import Origin, world_to_cell

ESCAPE_M = 0.5  # m: from an impassable cell the walk starts at the nearest finite cell this
#                 close (the inflation round an obstacle the laser found next to the robot
#                 can cover the robot's cell and more than the 5×5 window round it)


class Lookahead(NamedTuple):
    x: float  # m, world: the end of the walk (a cell centre)
    y: float
    value: float  # field value there
    curvature: float  # 1/m, the sharpest arc from the start through a later cell of the
    #                   walk, tangent to its first cells (>= 0): how hard the path ahead turns
    length: float  # m walked (shorter than asked at the goal or a local minimum)


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels now, not in the first iteration: for
    a writable field and for a read-only one, as a message's buffer gives (numba compiles
    each apart: seconds in the first iteration, which left a driver STALE and the robot held)."""
    field = np.arange(25, dtype=np.float32).reshape(5, 5)
    read_only = field.copy()
    read_only.flags.writeable = False
    for grid in (field, read_only):
        _walk(grid, 2, 2, 3.0, 3)
        _path(grid, 2, 2, 3.0, 3)


def walk_path(field: np.ndarray, resolution: float, origin: Origin, x: float, y: float,
              distance: float) -> np.ndarray:
    """(N, 2) world points (m): (x, y), then the cell centres of the walk of
    :func:`look_ahead` for ``distance`` m (just (x, y) at the goal or off the grid): the way
    the field will take the robot."""
    row, col = world_to_cell(x, y, resolution, origin)
    h, w = field.shape
    start = np.array([[x, y]])
    if not (0 <= row < h and 0 <= col < w):
        return start
    cells = _path(field, row, col, max(1.0, distance / resolution), _escape(resolution))
    world = np.column_stack((origin[0] + (cells[:, 1] + 0.5) * resolution,
                             origin[1] + (cells[:, 0] + 0.5) * resolution))
    return np.vstack((start, world))


def look_ahead(field: np.ndarray, resolution: float, origin: Origin, x: float, y: float,
               distance: float) -> Lookahead | None:
    """Walk steepest descent (8 neighbours, the largest drop per cell of distance) from the
    cell of (x, y) m for ``distance`` m; None when no neighbour is lower (the goal, a local
    minimum) or the cell is outside the grid. From an impassable cell the walk starts at the
    lowest finite cell of its 5×5 window, or without one the nearest finite cell within
    ESCAPE_M: the way out of the inflation of an obstacle found next to the robot (without
    it the driver braked there for good)."""
    row, col = world_to_cell(x, y, resolution, origin)
    h, w = field.shape
    if not (0 <= row < h and 0 <= col < w):
        return None
    found, er, ec, value, turn, cells = _walk(field, row, col, max(1.0, distance / resolution),
                                              _escape(resolution))
    if not found:
        return None
    return Lookahead(origin[0] + (ec + 0.5) * resolution, origin[1] + (er + 0.5) * resolution,
                     value, turn / resolution, cells * resolution)


def _escape(resolution: float) -> int:
    """Cells of ESCAPE_M (at least the 5×5 window's 2)."""
    return max(2, int(math.ceil(ESCAPE_M / resolution)))


@numba.njit(cache=True)
def _start(field, row, col, escape):
    """(found, row, col, value): the walk's first cell, ``(row, col)`` itself when finite,
    else the lowest finite cell of its 5×5 window, else the nearest finite cell within
    ``escape`` cells (the lower of equally near ones)."""
    h, w = field.shape
    here = float(field[row, col])
    if math.isfinite(here):
        return True, row, col, here
    best, r, c = math.inf, row, col
    for rr in range(max(0, row - 2), min(h, row + 3)):
        for cc in range(max(0, col - 2), min(w, col + 3)):
            v = float(field[rr, cc])
            if v < best:
                best, r, c = v, rr, cc
    if math.isfinite(best):
        return True, r, c, best
    nearest = math.inf
    for rr in range(max(0, row - escape), min(h, row + escape + 1)):
        for cc in range(max(0, col - escape), min(w, col + escape + 1)):
            v = float(field[rr, cc])
            d = (rr - row) ** 2 + (cc - col) ** 2
            if math.isfinite(v) and d <= escape * escape and (
                    d < nearest or (d == nearest and v < best)):
                nearest, best, r, c = d, v, rr, cc
    return math.isfinite(best), r, c, best


@numba.njit(cache=True)
def _descend(field, r, c, here):
    """The neighbour of ``(r, c)`` with the largest drop per cell of distance, (-1, -1) when
    none is lower than ``here``."""
    h, w = field.shape
    best_key, br, bc = 0.0, -1, -1
    for dr in range(-1, 2):
        for dc in range(-1, 2):
            if dr == 0 and dc == 0:
                continue
            rr, cc = r + dr, c + dc
            if rr < 0 or rr >= h or cc < 0 or cc >= w:
                continue
            v = float(field[rr, cc])
            if not math.isfinite(v):
                continue
            if dr != 0 and dc != 0 and not (math.isfinite(field[r, cc])
                                            or math.isfinite(field[rr, c])):
                continue  # no squeezing between diagonal corners
            key = (v - here) / math.hypot(dr, dc)
            if key < best_key:
                best_key, br, bc = key, rr, cc
    return br, bc


@numba.njit(cache=True)
def _walk(field, row, col, max_cells, escape):
    found, r, c, here = _start(field, row, col, escape)
    if not found:
        return False, -1, -1, math.inf, 0.0, 0.0
    walked = 0.0
    steps = 0
    first_dr, first_dc = 0.0, 0.0
    turn = 0.0
    heading = 0.0
    while walked < max_cells:
        br, bc = _descend(field, r, c, here)
        if br < 0:
            break
        step = math.hypot(br - r, bc - c)
        walked += step
        steps += 1
        # The path's direction, smoothed over its first cells; then how far it turns away.
        if walked <= 3.0:
            first_dr += br - r
            first_dc += bc - c
            heading = math.atan2(first_dr, first_dc)
        else:
            delta = math.atan2(br - row, bc - col) - heading
            chord = math.hypot(br - row, bc - col)
            bend = 1.0 if delta >= 0.5 * math.pi else math.sin(delta)
            curvature = 2.0 * bend / chord  # per cell
            if curvature > turn:
                turn = curvature
        r, c, here = br, bc, float(field[br, bc])
    if steps == 0:
        return False, -1, -1, math.inf, 0.0, 0.0
    return True, r, c, here, turn, walked


@numba.njit(cache=True)
def _path(field, row, col, max_cells, escape):
    """The cells (row, col) of the walk (as :func:`_walk`, without its start cell)."""
    out = np.empty((int(max_cells) + 8, 2), np.int64)
    n = 0
    found, r, c, here = _start(field, row, col, escape)
    if not found:
        return out[:0]
    if r != row or c != col:  # a start moved off an impassable cell is part of the way
        out[0, 0], out[0, 1] = r, c
        n = 1
    walked = 0.0
    while walked < max_cells and n < out.shape[0]:
        br, bc = _descend(field, r, c, here)
        if br < 0:
            break
        walked += math.hypot(br - r, bc - c)
        r, c, here = br, bc, float(field[br, bc])
        out[n, 0], out[n, 1] = r, c
        n += 1
    return out[:n]
