"""Looking ahead down the field (Follow-Gradient's and VFF's direction) and which echoes the
field explains (VFF's preconditions)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jde_runtime.config.params import apply_overrides, node_params
from navigation import lookahead
from navigation.echo_filter import unexplained
from navigation.follow import follow_gradient, turn_speed
from navigation.gradient import GradientParams, plan_gradient
from navigation.lookahead import look_ahead
from schemas.body import follow_params

RES = 0.05


def corridor_field(turn: bool) -> np.ndarray:
    """The field of a 1 m wide corridor along +x from x = 0 to 6 m, turning north at x = 5
    when ``turn`` (goal at its end)."""
    occupied = np.ones((120, 160), bool)
    occupied[40:60, 10:130] = False  # y 2-3 m, x 0.5-6.5 m
    goal = (6.0, 2.5)
    if turn:
        occupied[40:110, 100:120] = False  # north arm, x 5-6 m
        goal = (5.5, 5.0)
    params = GradientParams(robot_radius=0.25, obstacle_influence=0.6, obstacle_peak=0.5,
                            stop_at_start=False, stop_margin=2.0, seed_radius=3.0,
                            route_step=0.5)
    return plan_gradient(occupied, RES, (0.0, 0.0), (1.0, 2.5), goal, params).field


def test_straight_ahead_and_no_curvature():
    field = corridor_field(turn=False)
    ahead = look_ahead(field, RES, (0.0, 0.0), 1.0, 2.5, 1.0)
    assert ahead.x == pytest.approx(2.0, abs=0.1) and ahead.y == pytest.approx(2.5, abs=0.06)
    assert ahead.curvature == pytest.approx(0.0, abs=0.05)
    assert ahead.length == pytest.approx(1.0, abs=RES * 1.5)


def test_a_turn_ahead_is_seen_and_slows_the_robot():
    field = corridor_field(turn=True)
    far = look_ahead(field, RES, (0.0, 0.0), 4.0, 2.5, 0.5)  # before the corner
    near = look_ahead(field, RES, (0.0, 0.0), 4.0, 2.5, 2.0)  # round it
    assert far.curvature < 0.2 < near.curvature
    assert near.y > 2.9  # the carrot is already in the north arm
    params = follow_params(apply_overrides(node_params("follow-gradient"),
                                           ["drive_control=false", "speed_control=false"]))
    straight = follow_gradient(corridor_field(False), RES, (0.0, 0.0), (4.5, 2.5, 0.0), 1.8,
                               0.0, params)
    corner = follow_gradient(field, RES, (0.0, 0.0), (4.5, 2.5, 0.0), 1.8, 0.0, params)
    assert corner.v < straight.v
    assert corner.direction > 0.05  # already turning towards the north arm
    assert turn_speed(1.0, 1.5) == pytest.approx(math.sqrt(1.5))
    assert turn_speed(0.0, 1.5) == math.inf and turn_speed(1.0, 0.0) == math.inf


def test_the_goal_and_impassable_starts():
    field = corridor_field(turn=False)
    assert look_ahead(field, RES, (0.0, 0.0), 6.0, 2.5, 1.0) is None  # at the goal
    assert look_ahead(field, RES, (0.0, 0.0), 99.0, 2.5, 1.0) is None  # off the grid
    # From just inside the inflated wall (inf) the walk starts at the nearest finite cell.
    ahead = look_ahead(field, RES, (0.0, 0.0), 2.0, 2.27, 1.0)
    assert ahead is not None and ahead.x > 2.0


def test_a_start_deep_in_the_inflation_of_a_found_obstacle_walks_out_of_it():
    """An obstacle the laser found right beside the robot inflates over the robot's cell and
    beyond its 5×5 window: the walk starts at the nearest finite cell (within ESCAPE_M), on
    the far side from the obstacle, instead of leaving the driver braking for good."""
    field = corridor_field(turn=False).copy()
    rows, cols = np.indices(field.shape)
    centre = (2.0, 2.65)  # m: a sensed cylinder just north of the robot, inflated by 0.3 m
    cell = np.hypot((cols + 0.5) * RES - centre[0], (rows + 0.5) * RES - centre[1])
    field[cell < 0.3] = np.inf
    robot = (2.0, 2.5)  # 0.15 m from its centre: 3 cells deep, no finite cell in the 5×5
    r, c = int(robot[1] / RES), int(robot[0] / RES)
    assert np.isinf(field[r - 2:r + 3, c - 2:c + 3]).all()
    ahead = look_ahead(field, RES, (0.0, 0.0), *robot, 1.0)
    assert ahead is not None and ahead.y < robot[1]  # out to the south, away from it
    path = lookahead.walk_path(field, RES, (0.0, 0.0), *robot, 1.0)
    assert math.hypot(*(path[1] - centre)) >= 0.3 - 1e-9  # its first cell is outside
    assert math.hypot(*(path[1] - robot)) <= lookahead.ESCAPE_M
    # The control: beyond ESCAPE_M of any finite cell there is still no way.
    field[cell < lookahead.ESCAPE_M + 0.3] = np.inf
    assert look_ahead(field, RES, (0.0, 0.0), *robot, 1.0) is None


def test_echoes_on_impassable_cells_are_explained():
    field = corridor_field(turn=False)
    pose = (1.0, 2.5, 0.0)
    points = np.array([[0.0, 0.5],  # on the corridor's north wall (y = 3.0)
                       [1.0, 0.0],  # in the corridor's middle: not in the map
                       [0.5, -0.3],  # 0.2 m from the south wall: inside the inflation
                       [99.0, 0.0]])  # off the map
    assert unexplained(points, pose, field, RES, (0.0, 0.0)).tolist() == [
        False, True, False, False]
    turned = unexplained(np.array([[0.5, 0.0]]), (1.0, 2.5, math.pi / 2), field, RES,
                         (0.0, 0.0))
    assert turned.tolist() == [False]  # 0.5 m north of the robot is the wall


def test_warm_up_compiles_what_a_driver_runs_on_a_message_field():
    """A field decoded from a message is a read-only array, which numba compiles apart: the
    warm-up must cover it, or the driver's first iteration stalls for seconds."""
    lookahead.warm_up()
    compiled = (len(lookahead._walk.signatures), len(lookahead._path.signatures))
    field = np.frombuffer(np.arange(400, dtype=np.float32).tobytes(), np.float32)
    field = field.reshape(20, 20)
    assert not field.flags.writeable
    lookahead.look_ahead(field, 0.05, (0.0, 0.0), 0.5, 0.5, 0.5)
    lookahead.walk_path(field, 0.05, (0.0, 0.0), 0.5, 0.5, 0.5)
    assert (len(lookahead._walk.signatures), len(lookahead._path.signatures)) == compiled
