"""Fuzzy toolkit, vicinity direction and the Follow-Gradient controller."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from jde_runtime.config.params import node_params
from navigation.follow import (
    FollowParams,
    follow_gradient,
    fuzzy_drive,
    limit_increase,
    wrap_angle,
)
from navigation.fuzzy import both, defuzzify, falling, rising, trapezoid, triangle
from navigation.vicinity import vicinity_direction
from schemas.body import follow_params


@pytest.fixture(scope="module")
def follow() -> FollowParams:
    return follow_params(node_params("follow-gradient"))


# --- fuzzy -------------------------------------------------------------------------------
def test_memberships():
    assert trapezoid(0.5, 0, 1, 2, 3) == pytest.approx(0.5)
    assert trapezoid(1.5, 0, 1, 2, 3) == 1.0
    assert trapezoid(2.75, 0, 1, 2, 3) == pytest.approx(0.25)
    assert trapezoid(-1, 0, 1, 2, 3) == trapezoid(4, 0, 1, 2, 3) == 0.0
    assert triangle(1.0, 0, 1, 2) == 1.0 and triangle(1.5, 0, 1, 2) == pytest.approx(0.5)
    assert falling(0.2, 0.5, 1.0) == 1.0 and falling(0.75, 0.5, 1.0) == pytest.approx(0.5)
    assert rising(0.75, 0.5, 1.0) == pytest.approx(0.5) and rising(2, 0.5, 1.0) == 1.0
    for x in np.linspace(-1, 2, 31):
        assert falling(x, 0.0, 1.0) + rising(x, 0.0, 1.0) == pytest.approx(1.0)
    assert both(0.5, 0.5) == pytest.approx(0.25)


def test_defuzzify_weighted_average():
    assert defuzzify([(1.0, 2.0), (3.0, 6.0)]) == pytest.approx(5.0)
    assert defuzzify([(0.0, 2.0)], default=-1.0) == -1.0


# --- vicinity ----------------------------------------------------------------------------
def plane(shape=(21, 21), angle=0.3):
    """A field decreasing along ``angle`` (world frame)."""
    rows, cols = np.mgrid[: shape[0], : shape[1]]
    return -(cols * math.cos(angle) + rows * math.sin(angle)).astype(np.float32)


def test_vicinity_5_looks_two_cells_ahead_3_only_one():
    field = plane(angle=0.0)  # descending east
    assert vicinity_direction(field, 10, 10, 3).direction == pytest.approx(0.0)
    field[12, 12] = -100.0  # a lower cell two cells away, north-east
    assert vicinity_direction(field, 10, 10, 3).direction == pytest.approx(0.0)
    five = vicinity_direction(field, 10, 10, 5)
    assert five.direction == pytest.approx(math.pi / 4) and five.cell == (12, 12)
    assert five.value == -100.0
    field[12, 12] = -10.0
    field[11, 12] = -100.0  # only the 5×5 window has the (1, 2) directions
    assert vicinity_direction(field, 10, 10, 5).direction == pytest.approx(math.atan2(1, 2))
    on_plane = vicinity_direction(plane(angle=0.45), 10, 10, 3)
    assert on_plane.direction == pytest.approx(math.pi / 4)


def test_vicinity_none_at_minimum_and_skips_impassable():
    rows, cols = np.mgrid[:11, :11]
    bowl = np.hypot(rows - 5, cols - 5).astype(np.float32)
    assert vicinity_direction(bowl, 5, 5, 5) is None
    field = plane(angle=0.0)
    field[8:13, 12] = np.inf  # wall east of the robot
    found = vicinity_direction(field, 10, 10, 5)
    assert found is not None and np.isfinite(found.value)
    assert found.cell[1] == 11
    with pytest.raises(ValueError):
        vicinity_direction(field, 10, 10, 4)


def test_vicinity_takes_the_steepest_descent_not_the_farthest_cell():
    # Nearly eastwards: the lowest cell of the 5×5 window is a corner-side cell (2, 1) only
    # because it is farther; the steepest drop per cell is straight east.
    field = plane(angle=0.1)
    assert vicinity_direction(field, 10, 10, 5).direction == pytest.approx(0.0)
    assert vicinity_direction(field, 10, 10, 3).direction == pytest.approx(0.0)
    assert vicinity_direction(plane(angle=0.4), 10, 10, 5).direction == pytest.approx(
        math.atan2(1, 2))
    assert vicinity_direction(plane(angle=0.7), 10, 10, 5).direction == pytest.approx(
        math.pi / 4)
    # Off the field (an impassable cell) the lowest finite cell is the way out.
    field[10, 10] = np.inf
    assert vicinity_direction(field, 10, 10, 5).cell == (10, 12) or \
        vicinity_direction(field, 10, 10, 5).value == np.nanmin(
            np.where(np.isfinite(field[8:13, 8:13]), field[8:13, 8:13], np.nan))


def test_vicinity_south_is_negative_angle():
    found = vicinity_direction(plane(angle=-math.pi / 2), 10, 10, 3)
    assert found.direction == pytest.approx(-math.pi / 2)


# --- fuzzy drive -------------------------------------------------------------------------
def free(params: FollowParams, **changes):
    return dataclasses.replace(params.drive, drive_control=False, **changes)


def test_no_advance_at_large_angle_error(follow):
    p = free(follow)
    for error in (p.angle_stop, 1.2, 2.5, -math.pi + 0.01):
        v, _ = fuzzy_drive(error, 10.0, 1.0, 0.0, p)
        assert v == 0.0
    v_aligned, _ = fuzzy_drive(0.0, 10.0, 0.0, 0.0, p)
    assert v_aligned == pytest.approx(p.v_max)
    v_mid, _ = fuzzy_drive(0.5 * (p.angle_ok + p.angle_stop), 10.0, 0.0, 0.0, p)
    assert 0 < v_mid < p.v_max


def test_w_sign_and_proportionality(follow):
    p = free(follow)
    small = [fuzzy_drive(e, 10.0, 0.0, 0.0, p)[1] for e in (0.05, 0.1, 0.2)]
    assert small == pytest.approx([p.w_gain * e for e in (0.05, 0.1, 0.2)])
    assert fuzzy_drive(-0.1, 10.0, 0.0, 0.0, p)[1] == pytest.approx(-small[1])
    assert fuzzy_drive(2.0, 10.0, 0.0, 0.0, p)[1] == pytest.approx(p.w_max)
    assert fuzzy_drive(-2.0, 10.0, 0.0, 0.0, p)[1] == pytest.approx(-p.w_max)
    ws = [fuzzy_drive(e, 10.0, 0.0, 0.0, p)[1] for e in np.linspace(0, math.pi, 50)]
    assert all(b >= a - 1e-12 for a, b in zip(ws, ws[1:], strict=False))  # monotonic


def test_speed_control_slows_near_goal_only_when_on(follow):
    on, off = free(follow, speed_control=True), free(follow, speed_control=False)
    far = fuzzy_drive(0.0, 10.0, 0.0, 0.0, on)[0]
    near = fuzzy_drive(0.0, 0.5, 0.0, 0.0, on)[0]
    nearer = fuzzy_drive(0.0, 0.1, 0.0, 0.0, on)[0]
    assert far > near > nearer > 0
    assert fuzzy_drive(0.0, 0.1, 0.0, 0.0, off)[0] == pytest.approx(off.v_max)


def test_drive_control_bounds_the_increase_only_when_on(follow):
    on = dataclasses.replace(follow.drive, drive_control=True)
    off = free(follow)
    v, w = fuzzy_drive(0.9, 10.0, 1.5, 0.0, on)  # must brake and turn hard
    assert v == 0.0  # braking is never delayed (paper: only the increment is limited)
    assert w == pytest.approx(on.max_dw)  # the rotation speed grows by max_dw at most
    v, w = fuzzy_drive(0.0, 10.0, 0.0, 0.0, on)
    assert v == pytest.approx(on.max_dv)
    v, _ = fuzzy_drive(0.0, 10.0, 1.0, 0.0, on)
    assert v == pytest.approx(1.0 + on.max_dv)
    _, w = fuzzy_drive(0.0, 10.0, 1.0, 1.2, on)  # aligned while turning: W drops to 0 at once
    assert w == 0.0
    assert fuzzy_drive(0.9, 10.0, 1.5, 0.0, off)[0] == 0.0
    assert fuzzy_drive(0.0, 10.0, 0.0, 0.0, off)[0] == pytest.approx(off.v_max)


def test_limit_increase():
    assert limit_increase(1.0, 1.5, 0.1) == pytest.approx(1.1)
    assert limit_increase(1.0, 0.2, 0.1) == pytest.approx(0.2)  # slowing down: at once
    assert limit_increase(-1.0, -1.5, 0.1) == pytest.approx(-1.1)
    assert limit_increase(-1.0, -0.3, 0.1) == pytest.approx(-0.3)
    assert limit_increase(1.0, -1.0, 0.1) == pytest.approx(-0.1)  # through zero, then grow
    assert limit_increase(0.0, -1.0, 0.1) == pytest.approx(-0.1)
    assert limit_increase(0.5, 0.0, 0.1) == 0.0


def test_follow_gradient_turns_towards_the_field(follow):
    field = plane((40, 40), angle=math.pi / 2) + 100.0  # goal is north (+y), 100 m away
    cmd = follow_gradient(field, 0.1, (0.0, 0.0), (2.0, 2.0, 0.0), 0.0, 0.0, follow)
    assert cmd.direction == pytest.approx(math.pi / 2)
    assert cmd.angle_error == pytest.approx(math.pi / 2)
    assert cmd.w > 0 and cmd.v == 0.0
    heading_right = follow_gradient(field, 0.1, (0.0, 0.0), (2.0, 2.0, math.pi / 2), 0.5, 0.0,
                                    follow)
    assert heading_right.v > 0.5 and abs(heading_right.w) < 1e-9
    outside = follow_gradient(field, 0.1, (0.0, 0.0), (-5.0, 2.0, 0.0), 1.0, 0.5, follow)
    assert outside.direction is None and outside.v < 1.0


def test_wrap_angle():
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)


def test_follow_params_validate(follow):
    with pytest.raises(ValueError):
        FollowParams(vicinity=4, drive=follow.drive)
