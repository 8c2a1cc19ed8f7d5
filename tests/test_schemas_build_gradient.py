"""Build-Gradient schema logic with a fake context (no Zenoh)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jde_runtime.config.params import apply_overrides, node_params
from jde_runtime.core.states import SchemaState
from maps import OccupancyMap, load_map
from navigation.gradient import GradientParams
from robot_interface.messages import OccupancyGrid, Pose
from schemas.body import planner_params
from schemas.build_gradient import BuildGradient, build_field
from schemas.navigation_messages import GRADIENT_STIMULUS, GradientField
from tests.schema_fakes import make_schema, modulate, step, wake

START = (2.0, 2.0)  # m, small map, west room
GOAL = (8.0, 4.0)  # m, east room, through the door at x = 6


@pytest.fixture(scope="module")
def small() -> OccupancyGrid:
    return load_map("small").to_message(3)


@pytest.fixture(scope="module")
def params() -> GradientParams:
    return planner_params(node_params("build-gradient"))


def test_field_is_compact_and_routes_from_start_to_goal(small, params):
    message = build_field(small, START, GOAL, 7, params)
    assert message.status == "ok", message.message
    assert (message.goal_id, message.map_version) == (7, 3)
    assert (message.width, message.height) == (small.width, small.height)
    assert len(message.field) == small.width * small.height * 4  # raw float32, not a list
    field, target = message.field_array(), message.target_array()
    route = message.route_array()
    assert np.allclose(route[0], START) and np.allclose(route[-1], GOAL)
    # The route goes through the door (x = 6, y 3.4-4.6) and the field decreases along it.
    crossing = route[np.argmin(np.abs(route[:, 0] - 6.0))]
    assert 3.4 < crossing[1] < 4.6
    occupancy = OccupancyMap.from_message(small)
    values = [field[occupancy.world_to_cell(x, y)] for x, y in route[::5]]
    assert all(np.isfinite(values)) and values[0] > values[-1]
    row, col = occupancy.world_to_cell(*GOAL)
    assert target[row, col] < 0.1
    assert math.isinf(field[occupancy.world_to_cell(6.0, 1.0)])  # the wall


@pytest.mark.parametrize(("goal", "status"), [
    ((3.0, 5.5), "goal_in_obstacle"),  # inside the box
    ((6.0, 1.0), "goal_in_obstacle"),  # in the wall
    ((12.0, 4.0), "goal_outside_map"),
    ((-1.0, 4.0), "goal_outside_map"),
])
def test_bad_goals_give_the_planner_reason(small, params, goal, status):
    message = build_field(small, START, goal, 1, params)
    assert message.status == status
    assert message.field == b"" and message.message


def test_unknown_cells_block_and_unreachable_goals_are_reported(small, params):
    cells = small.cells_array().copy()
    occupancy = OccupancyMap.from_message(small)
    _, door_col = occupancy.world_to_cell(6.0, 4.0)
    cells[:, door_col - 2:door_col + 3] = 2  # an unknown band closes the door
    closed = OccupancyGrid(name="closed", version=1, resolution=small.resolution,
                           width=small.width, height=small.height, cells=cells.tobytes())
    assert build_field(closed, START, GOAL, 1, params).status == "unreachable"


def test_schema_builds_once_per_goal_and_serves_it(small):
    schema, ctx = make_schema(BuildGradient, "build-gradient")
    keys = ctx.keys
    ctx.replies[keys.map] = small
    wake(schema, ctx, goal_x=GOAL[0], goal_y=GOAL[1], goal_id=4)
    step(schema, ctx, 0.1)
    assert ctx.of_key(keys.stimulus(GRADIENT_STIMULUS)) == []  # no pose yet: nothing to plan from
    ctx.feed(keys.pose, Pose(stamp=0.1, x=START[0], y=START[1]))
    for _ in range(3):
        step(schema, ctx, 0.1)
    fields = ctx.of_key(keys.stimulus(GRADIENT_STIMULUS))
    assert [(f.goal_id, f.status) for f in fields] == [(4, "ok")]
    assert (fields[0].start_x, fields[0].start_y) == START
    assert ctx.served[keys.stimulus(GRADIENT_STIMULUS)]() is fields[0]
    modulate(schema, goal_x=2.0, goal_y=6.5, goal_id=5)
    step(schema, ctx, 0.1)
    latest = ctx.of_key(keys.stimulus(GRADIENT_STIMULUS))[-1]
    assert (latest.goal_id, latest.status, latest.goal_x) == (5, "ok", 2.0)


def test_schema_reports_a_missing_map():
    schema, ctx = make_schema(BuildGradient, "build-gradient")
    ctx.feed(ctx.keys.pose, Pose(stamp=0.0, x=START[0], y=START[1]))
    wake(schema, ctx, goal_x=GOAL[0], goal_y=GOAL[1], goal_id=2)
    step(schema, ctx, 0.1)
    [field] = ctx.of_key(ctx.keys.stimulus(GRADIENT_STIMULUS))
    assert isinstance(field, GradientField) and (field.goal_id, field.status) == (2, "no_map")


def test_a_kept_field_is_said_again_when_woken_and_dropped_on_a_new_simulation(small):
    schema, ctx = make_schema(BuildGradient, "build-gradient")
    keys = ctx.keys
    gradient = keys.stimulus(GRADIENT_STIMULUS)
    ctx.replies[keys.map] = small
    ctx.feed(keys.pose, Pose(stamp=0.0, x=START[0], y=START[1]))
    wake(schema, ctx, goal_x=GOAL[0], goal_y=GOAL[1], goal_id=4)
    step(schema, ctx, 0.1)
    [built] = ctx.of_key(gradient)
    ctx.command(SchemaState.SLEPT, {})
    # Woken again for the same goal (a restarted Navigation, or one that wants the sensed
    # obstacles in): the good field is kept, not rebuilt, and published once more.
    wake(schema, ctx, goal_x=GOAL[0], goal_y=GOAL[1], goal_id=4)
    step(schema, ctx, 0.1)
    step(schema, ctx, 0.1)
    assert ctx.of_key(gradient) == [built, built]
    # A new simulation with the robot elsewhere: the field is built again from there.
    ctx.feed(keys.pose, Pose(stamp=0.0, x=2.0, y=6.5))
    ctx.clock_reset()
    step(schema, ctx, 0.1)
    latest = ctx.of_key(gradient)[-1]
    assert latest is not built and (latest.goal_id, latest.status) == (4, "ok")
    assert (latest.start_x, latest.start_y) == (2.0, 6.5)


def test_room_to_spare_where_it_fits_else_the_clutter_floor(small):
    """The small map's 1.2 m door: a 0.52 m robot with the roomy inflation (0.10 m) does not
    fit through it, with the clutter's least clearance (0.05 m) it does; the schema plans with
    the roomy one first and falls back."""
    from schemas.body import planner_choices

    body = ["robot.radius=0.52", "robot.clearance=0.05", "robot.clearance_open=0.1"]
    wide, tight = planner_choices(apply_overrides(node_params("build-gradient"), body))
    assert (wide.robot_radius, tight.robot_radius) == pytest.approx((0.62, 0.57))
    assert build_field(small, START, GOAL, 1, wide).status == "unreachable"
    assert build_field(small, START, GOAL, 1, tight).status == "ok"
    roomy = build_field(small, START, (4.5, 2.0), 1, wide)  # same room: the roomy one
    assert roomy.status == "ok"
    schema, ctx = make_schema(BuildGradient, "build-gradient", *body)
    ctx.replies[ctx.keys.map] = small
    ctx.feed(ctx.keys.pose, Pose(stamp=0.0, x=START[0], y=START[1]))
    wake(schema, ctx, goal_x=GOAL[0], goal_y=GOAL[1], goal_id=3)
    step(schema, ctx, 0.1)
    [field] = ctx.of_key(ctx.keys.stimulus(GRADIENT_STIMULUS))
    assert field.status == "ok"
    assert schema._planner == tight
