"""Incremental replanning (navigation/replan.py): the field kept up to date with sensed cells
is the one planned from scratch on the map with them, near the robot, and clears again."""

from __future__ import annotations

import numpy as np
import pytest

from jde_runtime.config.params import node_params
from maps import load_map
from navigation.gradient import PlanningError, plan_gradient
from navigation.replan import FieldState
from schemas.body import planner_params

GOAL = (8.5, 6.5)
ROBOT = (1.5, 1.5)


@pytest.fixture(scope="module")
def setting():
    occupancy = load_map("small")
    params = planner_params(node_params("build-gradient"))
    plan = plan_gradient(occupancy.solid, occupancy.resolution, occupancy.origin[:2], ROBOT,
                         GOAL, params)
    return occupancy, params, plan


def disc(occupancy, centre, radius):
    rows, cols = np.mgrid[0:occupancy.height, 0:occupancy.width]
    x = occupancy.origin[0] + (cols + 0.5) * occupancy.resolution
    y = occupancy.origin[1] + (rows + 0.5) * occupancy.resolution
    return np.hypot(x - centre[0], y - centre[1]) < radius


def fresh_state(setting) -> FieldState:
    occupancy, params, plan = setting
    return FieldState.build(occupancy.solid, plan.target, occupancy.resolution,
                            occupancy.origin[:2], GOAL, params)


def test_built_state_is_the_plan(setting):
    _, _, plan = setting
    state = fresh_state(setting)
    assert np.array_equal(np.isinf(state.field), np.isinf(plan.field))
    finite = np.isfinite(plan.field)
    assert np.allclose(state.field[finite], plan.field[finite], atol=1e-5)


@pytest.mark.parametrize("blocker", [((3.0, 2.5), 0.4), ((7.5, 5.0), 0.4)])  # either room
def test_sensed_cells_give_the_field_planned_with_them(setting, blocker):
    occupancy, params, _ = setting
    state = fresh_state(setting)
    sensed = disc(occupancy, *blocker)
    assert state.update(sensed, ROBOT, stop_margin=20.0)
    assert not state.update(sensed, ROBOT, stop_margin=20.0)  # nothing new: no work
    full = plan_gradient(occupancy.solid | sensed, occupancy.resolution, occupancy.origin[:2],
                         ROBOT, GOAL, params)
    assert np.array_equal(state.impassable, full.impassable)
    reached = np.isfinite(state.target)
    assert np.array_equal(reached, np.isfinite(full.target))
    assert np.allclose(state.target[reached], full.target[reached], atol=1e-4)
    route = state.route(ROBOT)
    assert route[0] == pytest.approx(ROBOT) and route[-1] == pytest.approx(GOAL)
    cols = ((route[:, 0] - occupancy.origin[0]) / occupancy.resolution).astype(int)
    rows = ((route[:, 1] - occupancy.origin[1]) / occupancy.resolution).astype(int)
    assert not full.impassable[rows, cols].any()  # round the sensed obstacle
    # It goes: the field is the map's again.
    assert state.update(np.zeros_like(sensed), ROBOT, stop_margin=20.0)
    fresh = fresh_state(setting)
    reached = np.isfinite(state.target)
    assert np.allclose(state.target[reached], fresh.target[reached], atol=1e-4)


def test_the_wave_stops_a_margin_past_the_robot(setting):
    occupancy, _, _ = setting
    state = fresh_state(setting)
    state.update(disc(occupancy, (3.0, 2.5), 0.4), ROBOT, stop_margin=1.0)
    value = state.target[int(ROBOT[1] / occupancy.resolution),
                         int(ROBOT[0] / occupancy.resolution)]
    assert np.isfinite(value)
    assert np.nanmax(np.where(np.isfinite(state.target), state.target, np.nan)) < value + 1.5


def test_a_blocked_door_cuts_the_way_until_it_clears(setting):
    occupancy, _, _ = setting
    state = fresh_state(setting)
    person = disc(occupancy, (6.0, 4.0), 0.3)  # someone standing in the only door
    state.update(person, ROBOT, stop_margin=20.0)
    with pytest.raises(PlanningError, match="no way"):
        state.route(ROBOT)
    state.update(np.zeros_like(person), ROBOT, stop_margin=20.0)  # he walks off
    assert state.route(ROBOT)[-1] == pytest.approx(GOAL)


def test_a_walled_in_robot_has_no_route(setting):
    occupancy, _, _ = setting
    state = fresh_state(setting)
    state.update(disc(occupancy, ROBOT, 0.8) & ~disc(occupancy, ROBOT, 0.6), ROBOT, 20.0)
    with pytest.raises(PlanningError, match="no way"):
        state.route(ROBOT)
