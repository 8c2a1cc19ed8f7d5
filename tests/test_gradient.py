"""Gradient planner: wave accuracy, walls, errors, route, robot radius."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from jde_runtime.config.params import node_params
from navigation.gradient import GradientParams, PlanningError, obstacle_field, plan_gradient
from schemas.body import planner_params
from schemas.navigation_messages import GRADIENT_STATUSES

RES = 0.05


@pytest.fixture(scope="module")
def params() -> GradientParams:
    return planner_params(node_params("build-gradient"))


def point(params: GradientParams, **changes) -> GradientParams:
    return dataclasses.replace(params, robot_radius=0.0, **changes)


def centres(shape, res=RES):
    rows, cols = np.mgrid[: shape[0], : shape[1]]
    return (cols + 0.5) * res, (rows + 0.5) * res


def wall_map(gap_low: float, gap_high: float, width_m=10.0, height_m=6.0, wall_x=5.0):
    """Vertical wall 0.1 m thick at wall_x with a gap between y = gap_low and gap_high."""
    occ = np.zeros((round(height_m / RES), round(width_m / RES)), bool)
    x, y = centres(occ.shape)
    occ |= (x > wall_x) & (x < wall_x + 0.1) & ~((y > gap_low) & (y < gap_high))
    return occ


@pytest.mark.parametrize("res", [0.05, 0.1])
def test_empty_map_within_2_percent_of_straight_line(params, res):
    occ = np.zeros((round(12 / res), round(10 / res)), bool)
    goal = (4.37, 7.81)
    plan = plan_gradient(occ, res, (0.0, 0.0), (1.0, 1.0), goal, point(params))
    x, y = centres(occ.shape, res)
    d = np.hypot(x - goal[0], y - goal[1])
    far = d > 1.0
    error = np.abs(plan.target[far] - d[far]) / d[far]
    assert error.max() < 0.02
    assert np.isfinite(plan.target).all()
    assert plan.route_length_m == pytest.approx(math.dist((1.0, 1.0), goal), rel=0.02)


def test_wave_goes_round_the_wall_not_through_it(params):
    occ = wall_map(0.5, 1.5)
    goal = (8.0, 4.0)
    plan = plan_gradient(occ, RES, (0.0, 0.0), (2.0, 4.0), goal, point(params))
    row, col = round(4.0 / RES - 0.5), round(2.0 / RES - 0.5)
    straight = math.dist((2.0, 4.0), goal)
    # shortest path: to the gap's upper corner, along the wall's thickness, to the goal
    detour = math.dist((2.0, 4.0), (5.0, 1.5)) + 0.1 + math.dist((5.1, 1.5), goal)
    assert plan.target[row, col] > 1.2 * straight
    assert plan.target[row, col] == pytest.approx(detour, rel=0.02)


def test_route_avoids_impassable_cells_and_reaches_goal(params):
    occ = wall_map(0.5, 1.6)
    start, goal = (2.0, 4.0), (8.0, 4.0)
    plan = plan_gradient(occ, RES, (0.0, 0.0), start, goal, params)
    route = plan.route
    assert tuple(route[0]) == pytest.approx(start) and tuple(route[-1]) == pytest.approx(goal)
    steps = np.hypot(*np.diff(route, axis=0).T)
    assert steps[:-1].max() < 2 * RES  # finer than a cell; the last segment sees the goal
    assert steps[-1] <= (params.seed_radius + 1) * RES
    pairs = zip(route[:-1], route[1:], strict=True)
    dense = np.concatenate([np.linspace(a, b, 10) for a, b in pairs])
    rows = np.floor(dense[:, 1] / RES).astype(int)
    cols = np.floor(dense[:, 0] / RES).astype(int)
    assert not plan.impassable[rows, cols].any()
    assert (dense[:, 1] < 1.6).any()  # it went through the gap
    start_cell = (round(start[1] / RES - 0.5), round(start[0] / RES - 0.5))
    assert plan.route_length_m == pytest.approx(plan.target[start_cell], rel=0.1)
    assert plan.route_length_m >= plan.target[start_cell] * 0.98


def test_obstacle_field_shape(params):
    occ = np.zeros((60, 60), bool)
    occ[:, 30] = True
    obstacle, impassable = obstacle_field(occ, RES, params)
    x, y = centres(occ.shape)
    side = occ.shape[0] * RES
    # m from the wall's face, or from the grid's edge (beyond it is solid, as in the simulator)
    distance = np.minimum.reduce([np.abs(x - 1.525) - 0.025, x, side - x, y, side - y])
    assert impassable[distance < params.robot_radius - 1e-9].all()
    assert not impassable[distance > params.robot_radius + 1e-9].any()
    free = ~impassable
    assert obstacle[free].max() <= params.obstacle_peak + 1e-6
    beyond = distance > params.robot_radius + params.obstacle_influence + 1e-9
    assert (obstacle[beyond] == 0).all()
    # decreasing away from the wall (up to where the grid's edge is nearer), slope below the
    # target field's 1 m/m
    row = obstacle[30, 31:45]
    assert (np.diff(row) <= 1e-7).all()
    assert (np.abs(np.diff(row)) / RES < 1.0).all()


def test_field_has_no_local_minimum(params):
    rng = np.random.default_rng(3)
    occ = np.zeros((120, 120), bool)
    for _ in range(25):
        r, c = rng.integers(5, 115, 2)
        occ[r - 3:r + 3, c - 1:c + 8] = True
    occ[:, :3] = occ[:, -3:] = occ[:3] = occ[-3:] = True
    goal = (5.0, 5.0)
    plan = plan_gradient(occ, RES, (0.0, 0.0), (1.0, 1.1), goal, params)
    field = np.pad(plan.field.astype(np.float64), 1, constant_values=np.inf)
    neighbours = np.min([np.roll(np.roll(field, dr, 0), dc, 1)
                         for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc], axis=0)[1:-1, 1:-1]
    x, y = centres(occ.shape)
    away = np.isfinite(plan.field) & (np.hypot(x - goal[0], y - goal[1]) > 3 * RES)
    assert away.sum() > 1000
    assert (neighbours[away] < plan.field[away]).all()


@pytest.mark.parametrize("gap, radius, passable", [
    (0.4, 0.0, True), (0.4, 0.25, False), (0.6, 0.25, True)])
def test_gap_and_robot_radius(params, gap, radius, passable):
    occ = wall_map(2.0, 2.0 + gap)
    p = dataclasses.replace(params, robot_radius=radius)
    if passable:
        plan = plan_gradient(occ, RES, (0.0, 0.0), (2.0, 4.0), (8.0, 4.0), p)
        assert plan.route[:, 1].min() < 2.0 + gap
    else:
        with pytest.raises(PlanningError) as caught:
            plan_gradient(occ, RES, (0.0, 0.0), (2.0, 4.0), (8.0, 4.0), p)
        assert caught.value.reason == "unreachable"


def test_no_squeezing_between_diagonal_corners(params):
    occ = np.zeros((40, 40), bool)
    idx = np.arange(40)
    occ[idx, idx] = True  # a diagonal line of cells touching only at their corners
    with pytest.raises(PlanningError) as caught:
        plan_gradient(occ, RES, (0.0, 0.0), (1.5, 0.3), (0.3, 1.5), point(params))
    assert caught.value.reason == "unreachable"


@pytest.mark.parametrize("start, goal, reason", [
    ((1.0, 1.0), (4.0, 4.0), "unreachable"),  # goal inside a closed box
    ((1.0, 1.0), (4.0, 3.5), "goal_in_obstacle"),  # on the box wall
    ((1.0, 1.0), (6.0, 1.0), "goal_outside_map"),
    ((1.0, 1.0), (1.0, -0.01), "goal_outside_map"),
    ((-1.0, 1.0), (1.0, 2.0), "start_outside_map"),
    ((4.0, 3.5), (1.0, 1.0), "start_in_obstacle"),
])
def test_errors_have_the_right_reason(params, start, goal, reason):
    occ = np.zeros((100, 100), bool)
    occ[70, 70:91] = occ[90, 70:91] = occ[70:91, 70] = occ[70:91, 90] = True
    with pytest.raises(PlanningError) as caught:
        plan_gradient(occ, RES, (0.0, 0.0), start, goal, point(params))
    assert caught.value.reason == reason
    assert caught.value.reason in GRADIENT_STATUSES
    assert str(caught.value)


def test_goal_closer_than_robot_radius_is_in_obstacle(params):
    occ = wall_map(0.0, 0.0)
    with pytest.raises(PlanningError) as caught:
        plan_gradient(occ, RES, (0.0, 0.0), (2.0, 4.0), (4.9, 3.0), params)
    assert caught.value.reason == "goal_in_obstacle"


def test_stop_at_start_limits_the_wave(params):
    occ = np.zeros((100, 200), bool)
    p = point(params, stop_at_start=True, stop_margin=1.0)
    plan = plan_gradient(occ, RES, (0.0, 0.0), (3.0, 2.5), (1.0, 2.5), p)
    assert np.isfinite(plan.target[50, 59])  # the start's cell
    reached = plan.target[np.isfinite(plan.target)]
    assert reached.max() <= 2.0 + 1.0 + 2 * RES
    assert not np.isfinite(plan.target[50, 150])
    assert plan.route_length_m == pytest.approx(2.0, rel=0.02)


def test_params_validation(params):
    with pytest.raises(ValueError):
        dataclasses.replace(params, obstacle_peak=params.obstacle_influence)
    with pytest.raises(ValueError):
        GradientParams.from_params({"robot_radius": 0.2})


def test_goal_reachable_only_by_squeezing_is_unreachable(params):
    occ = np.zeros((40, 40), bool)
    occ[19, 20] = occ[21, 20] = occ[20, 19] = occ[20, 21] = True  # diagonals left free
    goal = (20.5 * RES, 20.5 * RES)  # centre of cell (20, 20)
    with pytest.raises(PlanningError) as caught:
        plan_gradient(occ, RES, (0.0, 0.0), (0.3, 0.3), goal, point(params))
    assert caught.value.reason == "unreachable"
    occ[20, 21] = False  # open one side: reachable, and around the corner
    plan = plan_gradient(occ, RES, (0.0, 0.0), (0.3, 0.3), goal, point(params))
    assert plan.route_length_m > math.dist((0.3, 0.3), goal)
