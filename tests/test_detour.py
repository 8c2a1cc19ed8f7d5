"""VFF's detour: the free corridor nearest the field's direction, with the margin kept."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navigation.detour import corridor_free, detour_heading, free_heading

BIN = np.array([[1.2 + 0.3 * math.cos(a), 0.3 * math.sin(a)]  # a 0.3 m bin 1.5 m ahead
                for a in np.linspace(0.5 * math.pi, 1.5 * math.pi, 15)])  # its near side


def test_a_clear_way_is_the_attraction_itself():
    assert free_heading(BIN + [0.0, 2.0], 0.0, 0.45, 1.5) == (0.0, 0)
    assert corridor_free(BIN, 0.0, 0.45, 0.5)  # beyond the reach
    assert corridor_free(-BIN, 0.0, 0.45, 1.5)  # behind the robot


def test_the_detour_turns_just_enough_to_keep_the_margin():
    heading, side = free_heading(BIN, 0.0, 0.45, 1.5)
    assert side in (1, -1) and heading == pytest.approx(side * abs(heading))
    c, s = math.cos(heading), math.sin(heading)
    across = np.abs(BIN[:, 1] * c - BIN[:, 0] * s)
    assert across.min() >= 0.45  # every echo of the bin at least the margin off the line
    smaller = heading - side * math.radians(4.0)
    assert not corridor_free(BIN, smaller, 0.45, 1.5)  # one step less would not do
    # The side it keeps, even when the other is nearer.
    shifted = BIN + [0.0, 0.1]  # the bin a little left: right is the shorter way
    assert free_heading(shifted, 0.0, 0.45, 1.5)[1] == -1
    assert free_heading(shifted, 0.0, 0.45, 1.5, side=1)[1] == 1


def test_a_gap_the_body_fits_is_taken_rather_than_skirted():
    sides = np.array([[x, y] for x in (0.4, 0.6, 0.8) for y in (0.3, -0.3)])
    heading, side = detour_heading(sides, 0.0, 0.45, 0.28, 1.5)
    assert (heading, side) == (None, 0)  # no detour: straight through, centred
    # A gap the body does not fit: round, on the free side.
    narrow = sides * [1.0, 0.5]
    heading, side = detour_heading(narrow, 0.0, 0.45, 0.28, 1.5)
    assert heading is not None and abs(heading) > math.radians(30)


def test_closed_all_round_gives_none():
    ring = np.array([[0.5 * math.cos(a), 0.5 * math.sin(a)]
                     for a in np.linspace(-math.pi, math.pi, 90)])
    assert free_heading(ring, 0.0, 0.3, 1.0) == (None, 0)
    assert detour_heading(ring, 0.0, 0.45, 0.28, 1.0) == (None, 0)
