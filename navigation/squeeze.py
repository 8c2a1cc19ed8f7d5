"""Squeezing through a gap the field leads through.

The planner may route between two obstacles with little room to spare (its inflation falls
back to ``robot.clearance`` where nothing wider is left), and there VFF's detour finds no
wide corridor, only the body's own along the attraction. VFF then steers by its repulsion,
which is lopsided: the laser sees 180°, so the obstacles on the side the robot faces push it
to the other side, and once it has turned there the ones on that side push it back. It turns
in place in the gap for good (BARN without a map: the stuck runs). Through such a gap the way
is the attraction itself, with the speed guard keeping the body off both sides.
"""

from __future__ import annotations

import numpy as np

from navigation.detour import EASY_TURN, corridor_free, free_heading


def squeezes(points: np.ndarray, attraction: float, wide: float, narrow: float,
             reach: float) -> bool:
    """True when no corridor ``wide`` m (half-width) opens within EASY_TURN of
    ``attraction`` (rad, robot frame) but one ``narrow`` m does along it, up to ``reach`` m,
    among the robot-frame ``points`` (m) that block: a gap the body fits through."""
    points = np.asarray(points, np.float64).reshape(-1, 2)
    if not len(points) or free_heading(points, attraction, wide, reach, 0, EASY_TURN)[0] \
            is not None:
        return False
    return corridor_free(points, attraction, narrow, reach)
