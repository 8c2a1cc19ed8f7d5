"""VFF's squeeze: a gap between obstacles the body fits through, and no wider way near the
field's direction (navigation.squeeze)."""

from __future__ import annotations

import math

import numpy as np

from navigation.squeeze import squeezes

WIDE, NARROW, REACH = 0.45, 0.28, 0.55  # m: way_half_width, body + hair, front at standstill


def posts(half_gap: float, x: float = 0.1) -> np.ndarray:
    """Two posts of radius 0.08 m either side of the robot, ``half_gap`` m from its axis
    to their centres, their near sides as echoes (robot frame)."""
    arc = np.linspace(-math.pi / 2, math.pi / 2, 9)
    upper = np.column_stack((x + 0.08 * np.sin(arc), half_gap - 0.08 * np.cos(arc)))
    return np.vstack((upper, upper * [1.0, -1.0]))


def test_a_gap_the_body_fits_with_no_wider_way_near_is_squeezed_through():
    gap = posts(0.25 + 0.08 + 0.08)  # 0.08 m to spare each side
    assert squeezes(gap, 0.0, WIDE, NARROW, REACH)
    assert not squeezes(gap[:9], 0.0, WIDE, NARROW, REACH)  # one post: round it, wide
    # The controls: a gap narrower than the body, and open space.
    assert not squeezes(posts(0.25 + 0.08 - 0.02), 0.0, WIDE, NARROW, REACH)
    assert not squeezes(np.empty((0, 2)), 0.0, WIDE, NARROW, REACH)


def test_a_wider_way_near_the_field_s_direction_is_no_squeeze():
    gap = posts(0.41)
    # The field points 45° left: a wide corridor opens within EASY_TURN of it.
    assert not squeezes(gap[9:], math.radians(45.0), WIDE, NARROW, REACH)
    # Beyond the reach the posts do not close the wide corridor either.
    assert not squeezes(posts(0.41, x=1.0), 0.0, WIDE, NARROW, REACH)
