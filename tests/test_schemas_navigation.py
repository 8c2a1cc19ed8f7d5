"""Navigation schema logic with a fake context (no Zenoh): phases, children, arbitration,
failures and the trace."""

from __future__ import annotations

import dataclasses
import uuid

import numpy as np
import pytest

from jde_runtime.config.params import node_params
from jde_runtime.core.states import SchemaState
from jde_runtime.wire.codec import pack_array
from jde_runtime.wire.runtime_messages import Clock
from maps import load_map
from robot_interface.messages import OccupancyGrid, Pose
from schemas.body import planner_params
from schemas.build_gradient import build_field
from schemas.navigation import Navigation
from schemas.navigation_messages import (
    GRADIENT_STIMULUS,
    GoalRequest,
    GoalResult,
    GradientField,
    NavigationStatus,
    goal_tag,
)
from schemas.trace import read_trace
from tests.schema_fakes import FakeContext, make_schema, modulate, step, wake

START = (2.0, 2.0)
GOAL = (8.0, 4.0)
DRIVERS = ("follow-gradient", "vff")
PARAMS = node_params("navigation")
DRIVING = [name for key in ("drivers", "perception") for name in PARAMS[key].split(",")]
"""What Navigation wakes once the field is built: its drivers, then their perception."""


@pytest.fixture(scope="module")
def small() -> OccupancyGrid:
    return load_map("small").to_message(1)


@pytest.fixture(scope="module")
def field_ok(small) -> GradientField:
    params = planner_params(node_params("build-gradient"))
    return build_field(small, START, GOAL, 1, params)


@pytest.fixture
def nav(small, tmp_path) -> tuple[Navigation, FakeContext]:
    schema, ctx = make_schema(Navigation, "navigation", f"trace_dir={tmp_path}")
    ctx.replies[ctx.keys.map] = small
    ctx.feed(ctx.keys.pose, Pose(stamp=0.0, x=START[0], y=START[1], controller=""))
    return schema, ctx


def statuses(ctx: FakeContext) -> list[NavigationStatus]:
    return ctx.of_key(ctx.keys.schema_status("navigation"))


def pose(ctx: FakeContext, x: float, y: float, v: float = 0.0, controller: str = "") -> None:
    ctx.feed(ctx.keys.pose, Pose(stamp=ctx.time, x=x, y=y, v=v, controller=controller))


def to_driving(schema: Navigation, ctx: FakeContext, field: GradientField) -> None:
    wake(schema, ctx, SchemaState.CHECKING, goal_x=GOAL[0], goal_y=GOAL[1], goal_id=1)
    assert step(schema, ctx, 0.2)
    ctx.transition(SchemaState.ACTIVE)
    step(schema, ctx, 0.2)
    ctx.feed(ctx.keys.stimulus(GRADIENT_STIMULUS), field)
    ctx.requests.clear()
    step(schema, ctx, 0.2)
    assert statuses(ctx)[-1].phase == "driving"
    for driver in DRIVING:  # the runtime applied the wakes
        ctx.children[driver] = SchemaState.CHECKING


def test_a_driver_that_is_down_is_woken_again_and_is_no_lack_of_progress(nav, field_ok):
    schema, ctx = nav
    to_driving(schema, ctx, field_ok)
    ctx.children["vff"] = SchemaState.SLEPT  # it restarted: asleep until woken
    ctx.requests.clear()
    for _ in range(int(schema.params["stuck_timeout_s"] / 0.2) + 10):
        pose(ctx, START[0], START[1])  # held still by the runtime meanwhile
        step(schema, ctx, 0.2)
    assert statuses(ctx)[-1].phase == "driving"  # not "stuck"
    wakes = [r for r in ctx.requests if r[:2] == ("wake", "vff")]
    assert len(wakes) >= 100 and all(r[2]["goal_id"] == 1 for r in wakes)
    assert schema.required_children() == DRIVING


def test_idle_without_a_goal(nav):
    schema, ctx = nav
    wake(schema, ctx, SchemaState.CHECKING)
    assert not step(schema, ctx, 0.2)
    assert statuses(ctx)[-1].phase == "idle"
    assert ctx.requests == [] and ctx.motors == []


def test_planning_then_driving(nav, field_ok):
    schema, ctx = nav
    wake(schema, ctx, SchemaState.CHECKING, goal_x=GOAL[0], goal_y=GOAL[1], goal_id=1)
    assert step(schema, ctx, 0.2)  # far from the goal: preconditions hold
    assert ctx.requests == []  # not ACTIVE yet: it does nothing
    ctx.transition(SchemaState.ACTIVE)
    step(schema, ctx, 0.2)
    assert ctx.queries == [ctx.keys.map]  # the map is captured once
    assert ctx.requests == [("wake", "build-gradient",
                             {"goal_x": GOAL[0], "goal_y": GOAL[1], "goal_id": 1})]
    assert ctx.motors[-1][:2] == (0.0, 0.0)  # held still while planning
    assert statuses(ctx)[-1].phase == "planning"
    ctx.feed(ctx.keys.stimulus(GRADIENT_STIMULUS), field_ok)
    ctx.requests.clear()
    step(schema, ctx, 0.2)
    assert ctx.requests == [("sleep", "build-gradient", {})] + [
        ("wake", name, {"goal_id": 1}) for name in DRIVING]
    assert {"follow-gradient", "vff", "give-way", "obstacles"} <= set(DRIVING)
    status = statuses(ctx)[-1]
    assert (status.phase, status.goal_id) == ("driving", 1)
    assert status.distance_left == pytest.approx(_route_length(field_ok), rel=0.1)


def _route_length(field: GradientField) -> float:
    route = field.route_array()
    return float(np.hypot(*np.diff(route, axis=0).T).sum())


def test_arrival_ends_the_run_and_writes_the_trace(nav, field_ok, tmp_path):
    schema, ctx = nav
    to_driving(schema, ctx, field_ok)
    for driver in DRIVERS:
        ctx.children[driver] = SchemaState.CHECKING
    ctx.children["follow-gradient"] = SchemaState.ACTIVE
    pose(ctx, 5.0, 3.9, v=1.0, controller="follow-gradient")
    assert step(schema, ctx, 0.2)
    assert statuses(ctx)[-1].in_control == "follow-gradient"
    ctx.children["vff"], ctx.children["follow-gradient"] = SchemaState.ACTIVE, SchemaState.READY
    pose(ctx, 6.0, 4.0, v=0.5, controller="vff")
    step(schema, ctx, 0.2)
    assert statuses(ctx)[-1].in_control == "vff"
    pose(ctx, GOAL[0] - 0.3, GOAL[1], v=0.3, controller="follow-gradient")
    assert not step(schema, ctx, 0.2)  # within proximity_threshold (0.4 m)
    ctx.transition(SchemaState.CHECKING)  # what the runtime does next
    assert statuses(ctx)[-1].phase == "arrived"
    assert not list(tmp_path.glob("*.npz"))  # still moving: recording the overshoot
    pose(ctx, GOAL[0] - 0.2, GOAL[1], v=0.0, controller="runtime")
    assert not step(schema, ctx, 0.2)
    assert statuses(ctx)[-1].phase == "arrived"  # latched although the robot moved on
    [path] = tmp_path.glob("*.npz")
    assert path.with_suffix(".png").stat().st_size > 1000
    trace = read_trace(path)
    assert (trace.goal_id, trace.phase) == (1, "arrived")
    samples = trace.samples_array()
    owners = [trace.controllers[int(i)] if i >= 0 else "" for i in samples[:, 4]]
    assert {"follow-gradient", "vff"} <= set(owners)
    assert samples[-1, 1] == pytest.approx(GOAL[0] - 0.2)
    assert trace.gradient is not None and trace.gradient.route == field_ok.route
    served = ctx.served[ctx.keys.schema_trace("navigation")]()
    assert served.goal_id == 1 and served.samples == trace.samples


@pytest.mark.parametrize(("goal", "reason"), [
    ((15.0, 4.0), "goal_outside_map"),
    ((3.0, 5.5), "goal_in_obstacle"),
])
def test_goal_checked_on_the_map_before_planning(nav, goal, reason, tmp_path):
    schema, ctx = nav
    wake(schema, ctx, SchemaState.ACTIVE, goal_x=goal[0], goal_y=goal[1], goal_id=3)
    step(schema, ctx, 0.2)
    status = statuses(ctx)[-1]
    assert (status.phase, status.reason) == ("failed", reason)
    assert not any(action == "wake" for action, _, _ in ctx.requests)
    assert not step(schema, ctx, 0.2)  # a failed goal: preconditions false
    assert read_trace(next(tmp_path.glob("*.npz"))).reason == reason


def test_planner_failure_is_the_reason(nav, small):
    schema, ctx = nav
    wake(schema, ctx, SchemaState.ACTIVE, goal_x=GOAL[0], goal_y=GOAL[1], goal_id=1)
    step(schema, ctx, 0.2)
    ctx.feed(ctx.keys.stimulus(GRADIENT_STIMULUS),
             GradientField(goal_id=1, status="unreachable", message="walled in"))
    step(schema, ctx, 0.2)
    status = statuses(ctx)[-1]
    assert (status.phase, status.reason, status.message) == ("failed", "unreachable",
                                                             "walled in")
    assert ("sleep", "build-gradient", {}) in ctx.requests
    assert not any(child in DRIVERS for _, child, _ in ctx.requests)


def test_a_field_of_another_goal_is_not_taken(nav, field_ok):
    schema, ctx = nav
    wake(schema, ctx, SchemaState.ACTIVE, goal_x=GOAL[0], goal_y=GOAL[1], goal_id=2)
    step(schema, ctx, 0.2)
    ctx.feed(ctx.keys.stimulus(GRADIENT_STIMULUS), field_ok)  # goal_id 1
    step(schema, ctx, 0.2)
    assert statuses(ctx)[-1].phase == "planning"


def test_no_progress_is_stuck(nav, field_ok):
    schema, ctx = nav
    to_driving(schema, ctx, field_ok)
    timeout = schema.params["stuck_timeout_s"]
    for _ in range(int(timeout / 0.2) - 2):
        pose(ctx, START[0] + 0.1, START[1])  # wobbling, no real progress
        step(schema, ctx, 0.2)
    assert statuses(ctx)[-1].phase == "driving"
    for _ in range(5):
        step(schema, ctx, 0.2)
    status = statuses(ctx)[-1]
    assert (status.phase, status.reason) == ("failed", "stuck")


def test_no_progress_wakes_the_planner_to_put_sensed_obstacles_in_the_field(nav, field_ok,
                                                                           small):
    schema, ctx = nav
    to_driving(schema, ctx, field_ok)
    ctx.children.update({name: SchemaState.CHECKING for name in DRIVING})
    wait = schema.params["replan_after_s"]
    ctx.requests.clear()
    for _ in range(int(wait / 0.2) - 1):
        pose(ctx, START[0] + 0.1, START[1])
        step(schema, ctx, 0.2)
    assert not ctx.requests  # not yet
    for _ in range(3):
        step(schema, ctx, 0.2)
    assert ctx.requests == [("wake", "build-gradient",
                             {"goal_x": GOAL[0], "goal_y": GOAL[1], "goal_id": 1})]
    before = statuses(ctx)[-1].distance_left
    # The planner's next revision: a longer way round (here: the same field, 3 m longer).
    longer = dataclasses.replace(
        field_ok, revision=1, field=pack_array(field_ok.field_array() + 3.0),
        target=pack_array(field_ok.target_array() + 3.0))
    ctx.feed(ctx.keys.stimulus(GRADIENT_STIMULUS), longer)
    step(schema, ctx, 0.2)
    assert statuses(ctx)[-1].distance_left == pytest.approx(before + 3.0, abs=0.01)
    # The longer way restarted the stuck clock: a full stuck_timeout_s from now.
    for _ in range(int(schema.params["stuck_timeout_s"] / 0.2) - 3):
        step(schema, ctx, 0.2)
    assert statuses(ctx)[-1].phase == "driving"
    assert ctx.requests.count(("wake", "build-gradient",
                               {"goal_x": GOAL[0], "goal_y": GOAL[1], "goal_id": 1})) == 1


def test_progress_is_not_stuck_and_the_goal_times_out(nav, field_ok):
    schema, ctx = nav
    schema.params["goal_timeout_s"] = 40.0
    to_driving(schema, ctx, field_ok)
    x = START[0]
    while ctx.time < 39.0:
        x += 0.02  # 0.1 m/s: slow but steady
        pose(ctx, x, START[1])
        step(schema, ctx, 0.2)
        assert statuses(ctx)[-1].phase == "driving"
    for _ in range(10):
        step(schema, ctx, 0.2)
    assert statuses(ctx)[-1].reason == "timeout"


def test_a_slept_driver_is_woken_again(nav, field_ok):
    schema, ctx = nav
    to_driving(schema, ctx, field_ok)
    ctx.children.update({name: SchemaState.CHECKING for name in DRIVING})
    ctx.children["follow-gradient"] = SchemaState.ACTIVE
    ctx.requests.clear()
    step(schema, ctx, 0.2)
    assert ctx.requests == []
    ctx.children["vff"] = SchemaState.SLEPT  # e.g. its process was restarted
    step(schema, ctx, 0.2)
    assert ctx.requests == [("wake", "vff", {"goal_id": 1})]


def test_cancel_and_new_goal(nav, field_ok, tmp_path):
    schema, ctx = nav
    to_driving(schema, ctx, field_ok)
    modulate(schema, goal_x=3.0, goal_y=7.0, goal_id=2)  # a new goal while driving
    ctx.requests.clear()
    ctx.children["follow-gradient"] = SchemaState.ACTIVE
    step(schema, ctx, 0.2)
    status = statuses(ctx)[-1]
    assert (status.goal_id, status.phase) == (2, "planning")
    assert ("sleep", "follow-gradient", {}) in ctx.requests
    assert ctx.requests[-1] == ("wake", "build-gradient",
                                {"goal_x": 3.0, "goal_y": 7.0, "goal_id": 2})
    assert read_trace(next(tmp_path.glob("*goal1.npz"))).reason == "preempted"
    ctx.transition(SchemaState.SLEPT)
    schema.on_sleep()  # jde-ctl cancel
    status = statuses(ctx)[-1]
    assert (status.goal_id, status.phase, status.reason) == (2, "failed", "cancelled")
    assert len(list(tmp_path.glob("*.npz"))) == 2
    wake(schema, ctx, SchemaState.CHECKING)  # woken again with the same goal: it restarts
    assert step(schema, ctx, 0.2)
    assert statuses(ctx)[-1].phase == "planning"


@pytest.mark.parametrize(("ready", "awake", "winner"), [
    (["follow-gradient", "vff"], DRIVERS, "vff"),
    (["vff", "follow-gradient"], DRIVERS, "vff"),
    ([], DRIVERS, "follow-gradient"),
    ([], ["vff"], None),
])
def test_arbitration_gives_vff_priority(nav, ready, awake, winner):
    schema, _ = nav
    assert schema.arbitrate(list(ready), list(awake)) == winner


def test_priority_is_a_parameter(small, tmp_path):
    schema, _ = make_schema(Navigation, "navigation", "priority=follow-gradient,vff")
    assert schema.arbitrate(["vff", "follow-gradient"], list(DRIVERS)) == "follow-gradient"


def test_every_pose_between_iterations_is_in_the_trace(nav, field_ok):
    schema, ctx = nav
    to_driving(schema, ctx, field_ok)
    before = len(schema._run.recorder)
    for i in range(4):  # 20 Hz poses within one 0.2 s period
        ctx.time += 0.05
        ctx.feed(ctx.keys.pose, Pose(stamp=ctx.time, x=5.0 + 0.05 * i, y=3.9, v=1.0,
                                     controller="follow-gradient"))
    schema.iterate()
    assert len(schema._run.recorder) - before == 4


def test_a_restarted_simulator_fails_the_goal_where_a_reset_replans(nav, field_ok):
    schema, ctx = nav
    ctx.feed(ctx.keys.clock, Clock(stamp=ctx.time, run=2))
    to_driving(schema, ctx, field_ok)
    # A reset (jde-eval's, its run counts up): replanning, the goal goes on.
    ctx.feed(ctx.keys.clock, Clock(stamp=0.0, run=3))
    ctx.clock_reset()  # what a host does when the schema clock jumps back
    step(schema, ctx, 0.2)
    assert (statuses(ctx)[-1].phase, statuses(ctx)[-1].reason) == ("planning", "")
    ctx.feed(ctx.keys.stimulus(GRADIENT_STIMULUS), field_ok)
    step(schema, ctx, 0.2)
    assert statuses(ctx)[-1].phase == "driving"
    # The simulator process started again (its runs from 0): its robot was teleported.
    ctx.feed(ctx.keys.clock, Clock(stamp=0.0, run=0))
    ctx.clock_reset()  # what a host does when the schema clock jumps back
    step(schema, ctx, 0.2)
    status = statuses(ctx)[-1]
    assert (status.phase, status.reason) == ("failed", "simulator_restarted")
    assert "simulator started again" in status.message


def results(ctx: FakeContext) -> list[GoalResult]:
    return ctx.of_key(ctx.keys.schema_result("navigation"))


def request(ctx: FakeContext, name: str, x: float, y: float) -> int:
    ctx.feed(ctx.keys.schema_goal("navigation"),
             GoalRequest(goal=name, goal_id=goal_tag(name), goal_x=x, goal_y=y))
    return goal_tag(name)


def test_the_goal_protocol_names_accepts_and_ends_each_goal_once(nav, field_ok):
    schema, ctx = nav
    first = "0" * 9 + uuid.uuid4().hex[9:]  # tag 1: the goal field_ok was built for
    assert request(ctx, first, *GOAL) == 1
    to_driving(schema, ctx, field_ok)
    assert (statuses(ctx)[-1].goal, statuses(ctx)[-1].accepted) == (first, True)
    assert results(ctx) == []  # running: no result yet
    second = uuid.uuid4().hex
    modulate(schema, goal_x=3.0, goal_y=7.0, goal_id=request(ctx, second, 3.0, 7.0))
    [preempted] = results(ctx)
    assert (preempted.goal, preempted.goal_id, preempted.result, preempted.reason) == (
        first, 1, "preempted", "preempted")
    step(schema, ctx, 0.2)
    assert (statuses(ctx)[-1].goal, statuses(ctx)[-1].accepted) == (second, True)
    ctx.transition(SchemaState.SLEPT)
    schema.on_sleep()  # jde-ctl cancel
    assert [(r.goal, r.result) for r in results(ctx)] == [(first, "preempted"),
                                                         (second, "cancelled")]
    # The run's last status (its feedback) goes out before its result.
    keys = [key for key, _ in ctx.published]
    assert keys[-2:] == [ctx.keys.schema_status("navigation"),
                         ctx.keys.schema_result("navigation")]
    third = uuid.uuid4().hex  # inside the box obstacle: refused on the map, never accepted
    wake(schema, ctx, SchemaState.CHECKING, goal_x=3.0, goal_y=5.5,
         goal_id=request(ctx, third, 3.0, 5.5))
    step(schema, ctx, 0.2)
    ctx.transition(SchemaState.ACTIVE)
    step(schema, ctx, 0.2)
    assert (results(ctx)[-1].goal, results(ctx)[-1].result, results(ctx)[-1].reason) == (
        third, "rejected", "goal_in_obstacle")
    assert not statuses(ctx)[-1].accepted and len(results(ctx)) == 3
