"""The schemas added for clutter and people, with a fake context: Obstacles (tracks and
sensed cells), Build-Gradient keeping the field up to date with them, Give-Way's and
Recovery's preconditions."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from jde_runtime.config.params import node_params
from jde_runtime.core.states import SchemaState
from jde_runtime.wire.codec import pack_array
from maps import load_map
from navigation.stall_recovery import Manoeuvre, heading_offset
from robot_interface.messages import LaserScan, Pose
from schemas.body import planner_params
from schemas.build_gradient import BuildGradient, build_field
from schemas.give_way import GiveWay
from schemas.navigation_messages import (
    GRADIENT_STIMULUS,
    SENSED_STIMULUS,
    TRACKS_STIMULUS,
    NavigationStatus,
    SensedObstacles,
    TrackedObstacle,
    TrackedObstacles,
)
from schemas.obstacles import Obstacles
from schemas.recovery import Recovery
from tests.schema_fakes import make_schema, step, wake

ROBOT = (1.5, 2.5)  # west room of the small map, facing east
GOAL = (8.5, 6.5)
BEAMS, FOV, RANGE = 181, math.pi, 8.0


@pytest.fixture(scope="module")
def small():
    return load_map("small").to_message(1)


@pytest.fixture(scope="module")
def field(small):
    return build_field(small, ROBOT, GOAL, 1, planner_params(node_params("build-gradient")))


def scan(stamp: float, seq: int, circles: list[tuple[float, float, float]],
         pose: tuple[float, float, float] = (*ROBOT, 0.0)) -> LaserScan:
    """A scan from ``pose`` seeing only ``circles`` (x, y, r), everything else out of range
    (the map's walls are the field's business: leaving them out keeps the test small)."""
    angles = -FOV / 2 + np.arange(BEAMS) * FOV / (BEAMS - 1)
    ranges = np.full(BEAMS, RANGE)
    for cx, cy, r in circles:
        dx, dy = cx - pose[0], cy - pose[1]
        for i, a in enumerate(angles + pose[2]):
            along = dx * math.cos(a) + dy * math.sin(a)
            across2 = dx * dx + dy * dy - along * along
            if along > 0 and across2 < r * r:
                ranges[i] = min(ranges[i], along - math.sqrt(r * r - across2))
    return LaserScan(stamp=stamp, seq=seq, angle_min=-FOV / 2, angle_increment=FOV / (BEAMS - 1),
                     range_max=RANGE, count=BEAMS, ranges=pack_array(ranges), x=pose[0],
                     y=pose[1], theta=pose[2])


def obstacles_schema(field):
    schema, ctx = make_schema(Obstacles, "obstacles")
    ctx.feed(ctx.keys.stimulus(GRADIENT_STIMULUS), field)
    wake(schema, ctx, goal_id=1)
    return schema, ctx


def test_a_person_walking_in_is_a_tracked_mover(field):
    schema, ctx = obstacles_schema(field)
    for k in range(20):  # walking south-west at 0.8 m/s across the room
        t = 0.1 * (k + 1)
        ctx.feed(ctx.keys.laser, scan(t, k + 1, [(4.2 - 0.56 * t, 4.0 - 0.56 * t, 0.3)]))
        step(schema, ctx, 0.1)
    latest = ctx.of_key(ctx.keys.stimulus(TRACKS_STIMULUS))[-1]
    [person] = latest.obstacles
    assert person.moving
    assert (person.vx, person.vy) == pytest.approx((-0.56, -0.56), abs=0.08)
    assert math.hypot(person.x - (4.2 - 0.56 * 2.0), person.y - (4.0 - 0.56 * 2.0)) < 0.1
    sensed = ctx.of_key(ctx.keys.stimulus(SENSED_STIMULUS))
    assert all(not message.mask().any() for message in sensed)  # a mover stays out of them


def test_a_bin_that_stays_is_sensed_and_clears_when_it_goes(field):
    schema, ctx = obstacles_schema(field)
    for k in range(20):
        ctx.feed(ctx.keys.laser, scan(0.1 * (k + 1), k + 1, [(3.5, 2.5, 0.3)]))
        step(schema, ctx, 0.1)
    tracks = ctx.of_key(ctx.keys.stimulus(TRACKS_STIMULUS))[-1]
    assert [t.moving for t in tracks.obstacles] == [False]
    sensed = ctx.of_key(ctx.keys.stimulus(SENSED_STIMULUS))[-1]
    rows, cols = np.nonzero(sensed.mask())
    x = sensed.origin_x + (cols + 0.5) * sensed.resolution
    y = sensed.origin_y + (rows + 0.5) * sensed.resolution
    assert len(x) >= 5 and np.abs(np.hypot(x - 3.5, y - 2.5) - 0.3).max() < 0.08
    for k in range(20, 25):  # taken away: the beams go through where it stood
        ctx.feed(ctx.keys.laser, scan(0.1 * (k + 1), k + 1, []))
        step(schema, ctx, 0.1)
    assert not ctx.of_key(ctx.keys.stimulus(SENSED_STIMULUS))[-1].mask().any()


def planner_with_first_field(small):
    """Build-Gradient on the small map, woken for GOAL with the robot at ROBOT, and the field
    of its first iteration."""
    schema, ctx = make_schema(BuildGradient, "build-gradient")
    ctx.replies[ctx.keys.map] = small
    ctx.feed(ctx.keys.pose, Pose(stamp=0.0, x=ROBOT[0], y=ROBOT[1]))
    wake(schema, ctx, goal_x=GOAL[0], goal_y=GOAL[1], goal_id=1)
    step(schema, ctx, 0.1)
    [first] = ctx.of_key(ctx.keys.stimulus(GRADIENT_STIMULUS))
    return schema, ctx, first


def test_build_gradient_puts_sensed_cells_into_the_field_when_woken_again(small, field):
    schema, ctx, first = planner_with_first_field(small)
    assert first.revision == 0
    # Sensed cells arrive (a crate between the robot and the door), the planner is awake.
    obstacles, octx = obstacles_schema(first)
    for k in range(15):
        octx.feed(octx.keys.laser, scan(0.1 * (k + 1), k + 1, [(3.5, 3.2, 0.35)]))
        step(obstacles, octx, 0.1)
    sensed = octx.of_key(octx.keys.stimulus(SENSED_STIMULUS))[-1]
    stale = dataclasses.replace(sensed, stamp=ctx.time + 5.0)  # from another run's clock
    ctx.feed(ctx.keys.stimulus(SENSED_STIMULUS), stale)
    step(schema, ctx, 0.1)
    assert len(ctx.of_key(ctx.keys.stimulus(GRADIENT_STIMULUS))) == 1  # not taken
    ctx.time = sensed.stamp  # the same clock as the Obstacles schema's
    ctx.feed(ctx.keys.stimulus(SENSED_STIMULUS), sensed)
    step(schema, ctx, 0.1)
    revised = ctx.of_key(ctx.keys.stimulus(GRADIENT_STIMULUS))[-1]
    assert revised.revision == 1 and revised.sensed_cells == int(sensed.mask().sum())
    cell = (int(3.2 / small.resolution), int(3.5 / small.resolution))
    assert np.isfinite(first.field_array()[cell]) and np.isinf(revised.field_array()[cell])
    step(schema, ctx, 0.1)  # the same sensed cells: nothing new
    assert ctx.of_key(ctx.keys.stimulus(GRADIENT_STIMULUS))[-1] is revised


def status(ctx, left: float, in_control: str = "follow-gradient") -> None:
    ctx.feed(ctx.keys.schema_status("navigation"),
             NavigationStatus(goal_id=1, phase="driving", distance_left=left,
                              in_control=in_control, stamp=ctx.time))


def test_recovery_is_ready_after_a_stall_a_bounded_number_of_times(field):
    schema, ctx = make_schema(Recovery, "recovery", "stall_s=2.0", "attempts=2")
    ctx.feed(ctx.keys.stimulus(GRADIENT_STIMULUS), field)
    wake(schema, ctx, SchemaState.CHECKING, goal_id=1)
    ready_at = []
    for k in range(150):
        ctx.feed(ctx.keys.pose, Pose(stamp=ctx.time, x=ROBOT[0], y=ROBOT[1]))
        status(ctx, 5.0 if k < 120 else 5.0, "give-way" if 40 <= k < 60 else "vff")
        if step(schema, ctx, 0.1):
            ready_at.append(round(ctx.time, 1))
            if schema._manoeuvre is not None:
                schema._manoeuvre.done = True  # the manoeuvre is the next test's business
    starts = [t for i, t in enumerate(ready_at) if i == 0 or t - ready_at[i - 1] > 0.15]
    assert len(starts) == 2  # two attempts, then no more
    assert starts[0] == pytest.approx(2.1, abs=0.25)
    assert starts[1] > 6.0 + 2.0  # yielding (k 40-60) did not count as stalling


def test_give_way_is_ready_for_someone_coming_at_the_robot(field):
    schema, ctx = make_schema(GiveWay, "give-way")
    ctx.time = 1.0
    ctx.feed(ctx.keys.stimulus(GRADIENT_STIMULUS), field)
    ctx.feed(ctx.keys.pose, Pose(stamp=1.0, x=ROBOT[0], y=ROBOT[1], v=0.5))
    wake(schema, ctx, SchemaState.CHECKING, goal_id=1)

    def tracks(*obstacles: TrackedObstacle) -> None:
        ctx.feed(ctx.keys.stimulus(TRACKS_STIMULUS),
                 TrackedObstacles(stamp=ctx.time, obstacles=list(obstacles)))

    tracks(TrackedObstacle(id=1, x=4.0, y=3.0, vx=0.0, vy=0.0, radius=0.3, moving=False))
    assert not schema.preconditions()  # a still thing is VFF's
    tracks(TrackedObstacle(id=1, x=3.0, y=2.8, vx=1.0, vy=0.0, radius=0.3, moving=True))
    assert not schema.preconditions()  # ahead, walking away faster than the robot
    tracks(TrackedObstacle(id=1, x=3.5, y=2.6, vx=-1.0, vy=0.0, radius=0.3, moving=True))
    assert schema.preconditions()  # coming at it
    assert schema.last_gap < 0.0


JACKAL = [[0.23, 0.21], [-0.23, 0.21], [-0.23, -0.21], [0.23, -0.21]]  # m, BARN's Jackal


def recovery_turn(field, footprint: list[list[float]] | None, seen_behind: bool) -> float:
    """W (rad/s) of Recovery's first turning command, the robot facing east. With
    ``seen_behind``, it faced west a moment before and saw two posts 0.30 m from its centre
    at ±2.2 rad (behind either side, now out of the 180° view, each 0.03 m from a side):
    whichever way it turns, a rear corner swings into one of them."""
    body = [f"robot.footprint={footprint}"] if footprint else []
    schema, ctx = make_schema(Recovery, "recovery", "back_off=0.0", *body)
    ctx.feed(ctx.keys.stimulus(GRADIENT_STIMULUS), field)
    wake(schema, ctx, SchemaState.CHECKING, goal_id=1)
    posts = [(ROBOT[0] + 0.30 * math.cos(a), ROBOT[1] + 0.30 * math.sin(a), 0.005)
             for a in (2.2, -2.2)]
    west = (*ROBOT, math.pi)
    if seen_behind:
        ctx.feed(ctx.keys.pose, Pose(stamp=ctx.time, x=ROBOT[0], y=ROBOT[1], theta=math.pi))
        ctx.feed(ctx.keys.laser, scan(ctx.time, 1, posts, west))
        status(ctx, 5.0)
        assert not step(schema, ctx, 0.1)
    ctx.feed(ctx.keys.pose, Pose(stamp=ctx.time + 0.1, x=ROBOT[0], y=ROBOT[1]))
    ctx.feed(ctx.keys.laser, scan(ctx.time + 0.1, 2, posts))  # they are behind: not seen
    schema._manoeuvre = Manoeuvre(schema._algorithm, (*ROBOT, 0.0), ctx.time,
                                  heading_offset(1, schema._algorithm))  # turn 1.2 rad off
    wake(schema, ctx, SchemaState.ACTIVE, goal_id=1)
    step(schema, ctx, 0.1)
    v, w, _, _ = ctx.motors[-1]
    assert v == 0.0
    return w


def test_recoverys_turn_in_place_is_guarded_for_a_polygon(field):
    """Recovery has the laser now: a polygon's turn in place stops before a rear corner
    swings into what it saw behind it (remembered out of the laser's view), as VFF's does."""
    speed = node_params("recovery")["turn_speed"]
    assert abs(recovery_turn(field, JACKAL, seen_behind=True)) < speed  # slowed or stopped
    # The controls: what it never saw does not hold it, and a disc turns freely.
    assert abs(recovery_turn(field, JACKAL, seen_behind=False)) == pytest.approx(speed)
    assert abs(recovery_turn(field, None, seen_behind=True)) == pytest.approx(speed)


def test_sensed_cells_that_close_every_way_give_the_maps_field_back(small):
    """A ring of sensed cells round the robot (say, cells sensed wider than the things in a
    tight gap): no way to the goal at any inflation. Build-Gradient publishes the map's own
    field again (not a field that is infinite at the robot, on which the drivers stood still
    for good), and follows the sensed cells again once a way opens."""
    schema, ctx, first = planner_with_first_field(small)
    rows, cols = np.indices((first.height, first.width))
    res = first.resolution
    d = np.hypot(first.origin_x + (cols + 0.5) * res - ROBOT[0],
                 first.origin_y + (rows + 0.5) * res - ROBOT[1])

    def sensed(mask: np.ndarray) -> SensedObstacles:
        return SensedObstacles(stamp=ctx.time, width=first.width, height=first.height,
                               resolution=res, origin_x=first.origin_x,
                               origin_y=first.origin_y,
                               cells=np.flatnonzero(mask).astype("<i4").tobytes())

    here = (int((ROBOT[1] - first.origin_y) / res), int((ROBOT[0] - first.origin_x) / res))
    ctx.feed(ctx.keys.stimulus(SENSED_STIMULUS), sensed((d > 0.9) & (d < 1.0)))
    step(schema, ctx, 0.1)
    closed = ctx.of_key(ctx.keys.stimulus(GRADIENT_STIMULUS))[-1]
    assert closed.revision == 1 and "no way" in closed.message
    assert np.array_equal(closed.field_array(), first.field_array())  # the map's own
    assert np.isfinite(closed.field_array()[here])
    # The control: half the ring leaves a way round; the sensed cells are in the field.
    ctx.time += 0.1
    ctx.feed(ctx.keys.stimulus(SENSED_STIMULUS),
             sensed((d > 0.9) & (d < 1.0) & (rows * res + first.origin_y < ROBOT[1])))
    for _ in range(3):  # (the first period may rebuild at the clutter's floor)
        step(schema, ctx, 0.1)
    opened = ctx.of_key(ctx.keys.stimulus(GRADIENT_STIMULUS))[-1]
    assert opened.revision > closed.revision and "no way" not in opened.message
    assert np.isfinite(opened.field_array()[here])
    assert not np.array_equal(opened.field_array(), first.field_array())
