"""The detour round an obstacle that blocks the way: the heading nearest the field's
recommendation whose corridor, as wide as the robot plus a margin, is free of echoes.

Plain VFF turns away from an obstacle by as much as its repulsion (∝ 1/d²) pushes: little
while it is far, a lot once it is close, so the robot goes straight at it and swerves at the
last moment, passing with whatever clearance is left. Searching for the free corridor
nearest the attraction turns the robot as soon as the obstacle blocks the way, by just what
keeps the margin, and it stays turned (the kept side) until the way along the attraction is
clear again.
"""

from __future__ import annotations

import math

import numpy as np

STEP = math.radians(4.0)  # rad between two headings tried
MAX_TURN = math.radians(100.0)  # rad: no detour heads further from the attraction
EASY_TURN = math.radians(60.0)  # rad: a detour this close to the attraction beats squeezing


def corridor_free(points: np.ndarray, heading: float, half_width: float,
                  reach: float | np.ndarray) -> bool:
    """No robot-frame point (m) lies ahead along ``heading`` (rad) within ``reach`` m (one
    for all, or one per point) and ``half_width`` m of that line (points behind the robot,
    along ≤ 0, do not count)."""
    c, s = math.cos(heading), math.sin(heading)
    along = points[:, 0] * c + points[:, 1] * s
    across = points[:, 1] * c - points[:, 0] * s
    return not bool(((along > 0.0) & (along <= reach) & (np.abs(across) < half_width)).any())


def free_heading(points: np.ndarray, attraction: float, half_width: float,
                 reach: float | np.ndarray, side: int = 0,
                 max_turn: float = MAX_TURN) -> tuple[float | None, int]:
    """(heading rad robot frame, side): the heading nearest ``attraction`` whose corridor is
    free (:func:`corridor_free`), searched on ``side`` (+1 left, −1 right of the attraction)
    when given, else on both, the nearer one winning (left on a tie); (None, 0) when every
    heading within ``max_turn`` is blocked. The attraction itself, when free, is side 0."""
    points = np.asarray(points, np.float64).reshape(-1, 2)
    sides = (side,) if side else (1, -1)
    tried = [(attraction, 0)] + [(attraction + s * k * STEP, s)
                                 for k in range(1, int(max_turn / STEP) + 1) for s in sides]
    # Every heading at once, in the order of preference: the same arithmetic, point by point,
    # as corridor_free (so the same answer), without a Python loop over the headings.
    c = np.array([math.cos(heading) for heading, _ in tried])[:, None]
    s = np.array([math.sin(heading) for heading, _ in tried])[:, None]
    along = points[:, 0] * c + points[:, 1] * s
    across = points[:, 1] * c - points[:, 0] * s
    blocked = ((along > 0.0) & (along <= reach) & (np.abs(across) < half_width)).any(axis=1)
    free = np.flatnonzero(~blocked)
    if free.size:
        return tried[int(free[0])]
    if side:  # the kept side is closed: try the other one before giving up
        return free_heading(points, attraction, half_width, reach, 0, max_turn)
    return None, 0


def detour_heading(points: np.ndarray, attraction: float, wide: float, narrow: float,
                   reach: float | np.ndarray, side: int = 0) -> tuple[float | None, int]:
    """The way past what blocks the attraction, in order of preference: a corridor ``wide``
    (m, half-width: the body plus the detour margin) within EASY_TURN of the attraction; the
    attraction itself when the body fits through (``narrow``: the body plus a hair), so a gap
    between two obstacles is passed rather than skirted far round; any ``wide`` corridor
    within MAX_TURN; any ``narrow`` one. (None, 0): none (the caller centres and crawls)."""
    heading, found = free_heading(points, attraction, wide, reach, side, EASY_TURN)
    if heading is not None:
        return heading, found
    if corridor_free(np.asarray(points, np.float64).reshape(-1, 2), attraction, narrow, reach):
        return None, 0
    heading, found = free_heading(points, attraction, wide, reach, side)
    if heading is not None:
        return heading, found
    return free_heading(points, attraction, narrow, reach, side)
