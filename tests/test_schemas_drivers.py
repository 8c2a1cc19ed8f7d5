"""Follow-Gradient and VFF schema logic with a fake context (no Zenoh)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jde_runtime.config.params import node_params
from jde_runtime.core.states import SchemaState
from jde_runtime.wire.codec import pack_array
from maps import load_map
from robot_interface.messages import LaserScan, OccupancyGrid, Pose
from schemas.body import planner_params
from schemas.build_gradient import build_field
from schemas.follow_gradient import FollowGradient
from schemas.navigation_messages import GRADIENT_STIMULUS, GradientField
from schemas.vff import VFF
from tests.schema_fakes import FakeContext, make_schema, step, wake

START = (2.0, 3.0)  # m, small map, west room
GOAL = (5.0, 3.0)  # m, straight east of START, same room
BEAMS = 181
ANGLE_MIN = -math.pi / 2  # rad
INCREMENT = math.pi / (BEAMS - 1)  # rad
RANGE_MAX = 8.0  # m


@pytest.fixture(scope="module")
def field() -> GradientField:
    small: OccupancyGrid = load_map("small").to_message(1)
    params = planner_params(node_params("build-gradient"))
    message = build_field(small, START, GOAL, 1, params)
    assert message.status == "ok"
    return message


def scan(stamp: float, obstacles: dict[float, float] | None = None, seq: int = 9,
         x: float = START[0], y: float = START[1], theta: float = 0.0) -> LaserScan:
    """A scan with echoes at {bearing rad: range m}, nothing else in range."""
    ranges = np.full(BEAMS, RANGE_MAX, np.float32)
    for bearing, distance in (obstacles or {}).items():
        ranges[round((bearing - ANGLE_MIN) / INCREMENT)] = distance
    return LaserScan(stamp=stamp, seq=seq, angle_min=ANGLE_MIN, angle_increment=INCREMENT,
                     range_max=RANGE_MAX, count=BEAMS, ranges=pack_array(ranges), x=x, y=y,
                     theta=theta)


def ready_driver(cls, name: str, field: GradientField, *overrides: str,
                 theta: float = 0.0, v: float = 0.0) -> FakeContext:
    schema, ctx = make_schema(cls, name, *overrides)
    ctx.time = 1.0
    ctx.feed(ctx.keys.stimulus(GRADIENT_STIMULUS), field)
    ctx.feed(ctx.keys.pose, Pose(stamp=1.0, x=START[0], y=START[1], theta=theta, v=v))
    wake(schema, ctx, SchemaState.CHECKING, goal_id=1)
    return schema, ctx


@pytest.mark.parametrize("vicinity", [3, 5])
def test_follow_gradient_heads_down_the_field(field, vicinity):
    schema, ctx = ready_driver(FollowGradient, "follow-gradient", field,
                               f"vicinity={vicinity}")
    assert step(schema, ctx, 0.1)  # preconditions always true
    assert ctx.motors == []  # only ACTIVE commands
    ctx.transition(SchemaState.ACTIVE)
    measured = ctx.time
    ctx.feed(ctx.keys.pose, Pose(stamp=measured, x=START[0], y=START[1], theta=0.0))
    step(schema, ctx, 0.1)
    v, w, stamp, _ = ctx.motors[-1]
    # Aligned with the goal, from standstill: V rises by max_dv (drive control), no turn.
    assert v == pytest.approx(schema.params["max_dv"])
    assert abs(w) < 0.05 and stamp == measured  # stamped with the pose it used


def test_follow_gradient_turns_towards_the_goal_before_advancing(field):
    schema, ctx = ready_driver(FollowGradient, "follow-gradient", field, "drive_control=false",
                               theta=math.pi / 2)  # facing north, goal to the east
    ctx.transition(SchemaState.ACTIVE)
    step(schema, ctx, 0.1)
    v, w, _, _ = ctx.motors[-1]
    assert v == 0.0 and w < -1.0  # large error: turn clockwise on the spot
    ctx.feed(ctx.keys.pose, Pose(stamp=ctx.time, x=START[0], y=START[1], theta=0.0))
    step(schema, ctx, 0.1)
    assert ctx.motors[-1][0] == pytest.approx(schema.params["v_max"])  # no drive control


def test_follow_gradient_stops_without_fresh_pose_or_field(field):
    schema, ctx = ready_driver(FollowGradient, "follow-gradient", field)
    ctx.transition(SchemaState.ACTIVE)
    step(schema, ctx, 1.0)  # the pose is 1 s old: older than input_timeout_s
    assert ctx.motors[-1][:2] == (0.0, 0.0)
    schema.params["goal_id"] = 2  # a goal whose field nobody built
    ctx.feed(ctx.keys.pose, Pose(stamp=ctx.time, x=START[0], y=START[1], v=0.5))
    step(schema, ctx, 0.1)
    v, _, _, _ = ctx.motors[-1]
    assert v == 0.0  # braking at once: drive control only limits speeding up
    assert ctx.queries == [ctx.keys.stimulus(GRADIENT_STIMULUS)]  # asked Build-Gradient once


def test_driver_fetches_a_field_published_before_it_subscribed(field):
    schema, ctx = make_schema(FollowGradient, "follow-gradient")
    ctx.replies[ctx.keys.stimulus(GRADIENT_STIMULUS)] = field
    ctx.feed(ctx.keys.pose, Pose(stamp=0.0, x=START[0], y=START[1]))
    wake(schema, ctx, SchemaState.ACTIVE, goal_id=1)
    step(schema, ctx, 0.1)
    assert ctx.motors[-1][0] > 0.0


@pytest.mark.parametrize(("obstacles", "v", "ready"), [
    ({}, 1.8, False),
    ({0.0: 1.1}, 1.8, True),  # ahead, inside the front at full speed (1.2 m)
    ({0.0: 1.3}, 1.8, False),  # ahead, beyond it
    ({0.0: 1.1}, 0.0, False),  # standing still the front is 0.55 m: clutter ahead is no threat
    ({0.0: 0.5}, 0.0, True),
    ({math.pi / 2: 0.3}, 0.0, True),  # to the left, inside security_half_width (0.32 m)
    ({math.pi / 2: 0.5}, 0.0, False),
    ({-math.pi / 2: 0.3}, 0.0, True),
])
def test_vff_ready_inside_the_security_rectangle(field, obstacles, v, ready):
    schema, ctx = ready_driver(VFF, "vff", field, "way_reach=0.0", "arc_guard=false", v=v)
    ctx.feed(ctx.keys.laser, scan(ctx.time, obstacles))
    assert schema.preconditions() is ready


def test_vff_ready_when_the_stopping_arc_would_touch_any_echo(field):
    # At 1.8 m/s the robot needs ~1.1 m to stop: an echo 1.3 m ahead, beyond the rectangle,
    # is on its stopping arc (with the body's 0.25 m) when it drives straight, not when it
    # turns hard away.
    schema, ctx = ready_driver(VFF, "vff", field, "way_reach=0.0", v=1.8)
    ctx.feed(ctx.keys.laser, scan(ctx.time, {0.0: 1.3}))
    assert schema.preconditions()
    schema, ctx = ready_driver(VFF, "vff", field, "way_reach=0.0", v=0.5)
    ctx.feed(ctx.keys.laser, scan(ctx.time, {0.0: 1.3}))
    assert not schema.preconditions()


def test_vff_ready_when_an_unexpected_echo_blocks_the_way_ahead(field):
    # Standing still, an echo 1.3 m ahead on the field's way: beyond the rectangle (0.55 m)
    # but within its front + way_reach (1.35 m): READY, so the detour starts early.
    schema, ctx = ready_driver(VFF, "vff", field)
    ctx.feed(ctx.keys.laser, scan(ctx.time, {0.0: 1.3}))
    assert schema.preconditions()
    # As far, but 0.6 m to the side of the way (beyond robot.radius + way_margin): not READY.
    schema, ctx = ready_driver(VFF, "vff", field)
    ctx.feed(ctx.keys.laser, scan(ctx.time, {math.atan2(0.6, 1.2): math.hypot(0.6, 1.2)}))
    assert not schema.preconditions()


def test_vff_sizes_are_parameters(field):
    # The rectangle reaches robot.radius (0.25 m) + security_front_reach ahead.
    fast = dict(v=1.8)  # at full speed the front is as long as the parameters allow
    schema, ctx = ready_driver(VFF, "vff", field, "security_front_reach=0.55",
                               "way_reach=0.0", "arc_guard=false", **fast)
    ctx.feed(ctx.keys.laser, scan(ctx.time, {0.0: 0.9}))
    assert not schema.preconditions()
    schema, ctx = ready_driver(VFF, "vff", field, "security_front_reach=0.75",
                               "way_reach=0.0", "arc_guard=false", **fast)
    ctx.feed(ctx.keys.laser, scan(ctx.time, {0.0: 0.9}))
    assert schema.preconditions()


def test_vff_rectangle_grows_with_the_robot(field):
    # The same reach on a bigger body: the echo at 0.9 m is now inside (0.4 + 0.55 m).
    schema, ctx = ready_driver(VFF, "vff", field, "security_front_reach=0.55",
                               "robot.radius=0.4", "way_reach=0.0", "arc_guard=false", v=1.8)
    ctx.feed(ctx.keys.laser, scan(ctx.time, {0.0: 0.9}))
    assert schema.preconditions()
    # Beside the robot: 0.4 m to the left is outside a 0.25 m body's sides (0.32 m) but
    # inside a 0.4 m one's (0.47 m).
    schema, ctx = ready_driver(VFF, "vff", field, "robot.radius=0.4", "way_reach=0.0")
    ctx.feed(ctx.keys.laser, scan(ctx.time, {1.5708: 0.4}))
    assert schema.preconditions()
    schema, ctx = ready_driver(VFF, "vff", field, "way_reach=0.0")
    ctx.feed(ctx.keys.laser, scan(ctx.time, {1.5708: 0.4}))
    assert not schema.preconditions()


def test_vff_stays_ready_for_hold_s_after_the_rectangle_was_invaded(field):
    schema, ctx = ready_driver(VFF, "vff", field, "hold_s=0.3", "memory_s=0.0")
    ctx.feed(ctx.keys.laser, scan(ctx.time, {0.0: 0.5}, seq=1))
    assert schema.preconditions()
    ctx.time += 0.2
    ctx.feed(ctx.keys.laser, scan(ctx.time, {}, seq=2))  # the obstacle is gone
    assert schema.preconditions()  # still READY: no flapping at the rectangle's edge
    ctx.time += 0.2
    ctx.feed(ctx.keys.laser, scan(ctx.time, {}, seq=3))
    assert not schema.preconditions()


def test_vff_remembers_an_obstacle_that_left_the_laser_view(field):
    # An echo just left of ahead; the robot then turns right by 100°: the echo is now beside
    # it, within the rectangle, but behind the 180° laser's horizon.
    schema, ctx = ready_driver(VFF, "vff", field, "hold_s=0.0", "memory_s=0.8")
    ctx.feed(ctx.keys.laser, scan(ctx.time, {0.3: 0.35}, seq=1))
    assert schema.preconditions()
    turned = -math.radians(100)
    ctx.time += 0.3
    ctx.feed(ctx.keys.laser, scan(ctx.time, {}, seq=2, theta=turned))
    assert schema.preconditions()
    ctx.time += 0.6  # older than memory_s: forgotten
    ctx.feed(ctx.keys.laser, scan(ctx.time, {}, seq=3, theta=turned))
    assert not schema.preconditions()
    # Without memory the same turn makes VFF drop out at once.
    schema, ctx = ready_driver(VFF, "vff", field, "hold_s=0.0", "memory_s=0.0")
    ctx.feed(ctx.keys.laser, scan(ctx.time, {0.3: 0.35}, seq=1))
    assert schema.preconditions()
    ctx.time += 0.3
    ctx.feed(ctx.keys.laser, scan(ctx.time, {}, seq=2, theta=turned))
    assert not schema.preconditions()


def test_vff_ignores_a_stale_scan(field):
    schema, ctx = ready_driver(VFF, "vff", field)
    ctx.feed(ctx.keys.laser, scan(ctx.time - 1.0, {0.0: 0.3}))
    assert not schema.preconditions()


def test_vff_steers_away_and_tags_the_scan_seq(field):
    schema, ctx = ready_driver(VFF, "vff", field)
    ctx.transition(SchemaState.ACTIVE)
    wall = {bearing: 0.45 / math.cos(bearing - 0.3) for bearing in np.linspace(0.0, 0.6, 13)}
    ctx.feed(ctx.keys.laser, scan(ctx.time, wall, seq=42))  # obstacle ahead-left
    ctx.feed(ctx.keys.pose, Pose(stamp=ctx.time, x=START[0], y=START[1], v=0.4))
    assert step(schema, ctx, 0.0)
    v, w, stamp, seq = ctx.motors[-1]
    assert seq == 42 and stamp == pytest.approx(ctx.time)
    assert w < 0.0  # turns right, away from it
    assert v < 0.4  # and slows down
