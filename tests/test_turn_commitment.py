"""Holding a turn in place to its end (navigation.turn_commitment)."""

from __future__ import annotations

import math

import pytest

from navigation.turn_commitment import TurnCommitment


def test_a_turn_in_place_is_held_until_the_robot_faces_it():
    turn = TurnCommitment(tolerance=0.2, max_s=3.0)
    assert turn.hold(0.0, 0.0, 1.5, in_place=True) == 1.5  # chosen, and held from now on
    # Half way round the laser shows the other side: the driver chooses back, the turn holds.
    assert turn.hold(0.5, 0.7, -1.2, in_place=True) == 1.5
    assert turn.hold(1.0, 1.4, -1.2, in_place=True) == -1.2  # facing it: chosen again
    # The control: a driver that advances (not turning in place) holds nothing.
    free = TurnCommitment(tolerance=0.2, max_s=3.0)
    assert free.hold(0.0, 0.0, 1.5, in_place=False) == 1.5
    assert free.hold(0.1, 0.1, -1.2, in_place=False) == -1.2


def test_a_turn_is_held_at_most_max_s_and_across_the_wrap():
    turn = TurnCommitment(tolerance=0.2, max_s=3.0)
    turn.hold(0.0, 2.9, -3.0, in_place=True)  # 0.38 rad the short way, across ±π
    assert turn.hold(0.1, 3.0, 0.0, in_place=False) == -3.0  # 0.28 rad to go
    assert turn.hold(0.2, -3.1, 0.0, in_place=False) == 0.0  # within the tolerance: over
    turn.hold(1.0, 0.0, math.pi / 2, in_place=True)
    assert turn.hold(3.9, 0.0, -1.0, in_place=False) == math.pi / 2
    assert turn.hold(4.1, 0.0, -1.0, in_place=False) == pytest.approx(-1.0)  # time is up
    turn.hold(5.0, 0.0, 1.0, in_place=True)
    turn.clear()  # VFF left control
    assert turn.hold(5.1, 0.0, -1.0, in_place=False) == -1.0
