"""The viewer's model and message building, in process: what the page and Foxglove are fed
from the raw samples (trail and its colours, resets, the schema tree with DEAD/STALE, laser
points), the mover states the simulator now publishes, and the ``jde`` dispatcher."""

from __future__ import annotations

import dataclasses
import math
import threading

import numpy as np
import pytest

from bringup import jde
from jde_runtime.config.params import node_params
from jde_runtime.transport.host import _wire_params
from jde_runtime.transport.zenoh_session import ZenohSettings
from jde_runtime.wire.codec import MalformedMessage
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import (
    Clock,
    IterationReport,
    SchemaDescription,
    SchemaInfo,
    StateChange,
    TreeReply,
)
from maps import load_map
from robot_interface.messages import LaserScan, Pose
from schemas.navigation_messages import NavigationStatus
from simulator.engine import SimConfig, encode
from simulator.sim_messages import MoverSpec, MoverStates
from tests.test_sim_world import _room_sim
from viewer import render
from viewer.state import LiveState, schema_rows, security_rectangle
from viewer.topics import message_type, rebase
from viewer.web import Viewer

KEYS = Keys("r")


def pose(x: float, y: float, controller: str = "follow-gradient", stamp: float = 1.0) -> bytes:
    return Pose(stamp=stamp, x=x, y=y, controller=controller).encode()


def test_trail_keeps_who_drove_where_and_restarts_with_a_new_goal_or_run() -> None:
    state = LiveState(KEYS)
    state.feed(KEYS.clock, Clock(stamp=0.0, run=0).encode())
    state.feed(KEYS.schema_status("navigation"), NavigationStatus(goal_id=1).encode())
    for i in range(10):  # 1 cm steps: one trail point per 3 cm
        state.feed(KEYS.pose, pose(1.0 + 0.01 * i, 2.0, stamp=0.05 * i))
    state.feed(KEYS.pose, pose(1.2, 2.0, "vff", stamp=1.0))
    epoch, start, points, owners = state.trail_since(-1, 0)
    assert start == 0 and owners == ["follow-gradient", "vff"]
    assert [round(p[0], 2) for p in points] == [1.0, 1.03, 1.06, 1.09, 1.2]
    assert [p[2] for p in points] == [0, 0, 0, 0, 1]
    assert state.trail_since(epoch, len(points))[2] == []  # nothing new
    state.feed(KEYS.schema_status("navigation"), NavigationStatus(goal_id=2).encode())
    assert state.trail_since(epoch, len(points))[:3] == (epoch + 1, 0, [])  # new goal: cleared
    state.feed(KEYS.pose, pose(3.0, 3.0, stamp=2.0))
    state.feed(KEYS.clock, Clock(stamp=0.0, run=1).encode())  # simulator reset
    assert state.trail_since(-1, 0)[2] == [] and state.map_wanted


def test_schema_rows_merge_live_states_and_flag_dead_and_stale() -> None:
    tree = TreeReply(schemas=[
        SchemaInfo(name="navigation", kind="actuation", state="ACTIVE", period=0.2,
                   iterations=50, last_iteration_stamp=9.9),
        SchemaInfo(name="vff", kind="actuation", state="READY", parent="navigation",
                   period=0.1, iterations=10, last_iteration_stamp=5.0),
        SchemaInfo(name="follow-gradient", kind="actuation", state="SLEPT",
                   parent="navigation", period=0.1, alive=False),
    ], motor_owner="vff")
    states = {"follow-gradient": StateChange(name="follow-gradient", state="ACTIVE",
                                             kind="actuation", parent="navigation")}
    reports = {"navigation": IterationReport(name="navigation", iteration=51, stamp=10.0)}
    rows = {row.name: row for row in schema_rows(tree, states, reports, {}, now=10.05)}
    assert [row.name for row in schema_rows(tree, states, reports, {}, 10.05)] == [
        "navigation", "follow-gradient", "vff"]  # parent first, then its children
    assert rows["navigation"].iterations == 51 and rows["navigation"].flags == []
    assert rows["navigation"].age_s == pytest.approx(0.05)
    assert rows["vff"].flags == ["STALE"]  # awake, nothing for 5 s of sim time
    assert rows["follow-gradient"].state == "ACTIVE" and rows["follow-gradient"].flags == [
        "DEAD"]
    state = LiveState(KEYS)
    state.set_tree(tree)
    state.set_alive(KEYS.schema_alive("navigation"), False)  # its token went: dead at once
    state.feed(KEYS.clock, Clock(stamp=10.0).encode())
    flags = {row.name: row.flags for row in state.snapshot().tree}
    assert flags["navigation"] == ["DEAD"]


def test_frame_has_laser_echoes_in_the_world_and_the_security_rectangle() -> None:
    ranges = np.full(5, 8.0, np.float32)
    ranges[2] = 2.0  # the beam straight ahead hits something 2 m away
    scan = LaserScan(stamp=1.0, seq=1, angle_min=-math.pi / 4, angle_increment=math.pi / 8,
                     range_max=8.0, count=5, ranges=ranges.tobytes(), x=1.0, y=1.0,
                     theta=math.pi / 2)
    assert render.laser_points(scan) == [1.0, 3.0]  # only the echo, north of the robot
    state = LiveState(KEYS)
    state.feed(KEYS.laser, scan.encode())
    state.feed(KEYS.pose, pose(1.0, 1.0))
    state.set_tree(TreeReply(schemas=[SchemaInfo(
        name="vff", kind="actuation", state="READY", period=0.1,
        params=described_vff())]))  # VFF's own parameters: its rectangle is derived
    frame = render.frame_message(state.snapshot(), state.trail_since(-1, 0), (0.25, 0.25))
    assert frame["laser"] == [1.0, 3.0]
    assert frame["security"] == pytest.approx({"front": 1.2, "back": 0.25, "half_width": 0.32,
                                               "invaded": True})
    assert frame["pose"]["controller"] == "follow-gradient"
    assert frame["trail"]["points"] == [1.0, 1.0, 0]


def test_the_simulator_publishes_where_the_movers_are() -> None:
    sink: list = []
    mover = MoverSpec(name="cart", shape="box", size=[0.6, 0.4], path=[[3, 3], [6, 3]],
                      speed=1.0)
    sim = _room_sim(SimConfig(), [mover], sink)
    for _ in range(100):  # 1 s
        sim.step()
    keys = Keys("t")
    states = [m for k, m in sink if k == keys.movers]
    assert len(states) >= 20  # at the pose rate
    last = states[-1]
    assert last.names == ["mover:cart"] and last.shapes == ["box"]
    x, y, _, a, b = last.poses_array()[0]
    assert x == pytest.approx(4.0, abs=0.05) and y == pytest.approx(3.0) and (a, b) == (
        pytest.approx(0.6), pytest.approx(0.4))
    assert MoverStates.decode(encode(last)) == last
    assert message_type(keys, keys.movers) is MoverStates


def test_keys_map_to_their_types_and_rebase_to_another_robot() -> None:
    assert message_type(KEYS, KEYS.laser) is LaserScan
    assert message_type(KEYS, KEYS.schema_status("navigation")) is NavigationStatus
    assert message_type(KEYS, KEYS.state("vff")) is StateChange
    assert message_type(KEYS, KEYS.schema_report("vff")) is IterationReport
    assert message_type(KEYS, "jde/r/elsewhere") is None
    assert rebase("jde/r/sensors/laser", KEYS, Keys("other")) == "jde/other/sensors/laser"
    assert rebase("jde/rr/sensors/laser", KEYS, Keys("other")) == "jde/rr/sensors/laser"


def test_jde_dispatches_subcommands_and_keeps_up(capsys: pytest.CaptureFixture[str]) -> None:
    assert jde.main(["--help"]) == 0
    assert {"up", "view", "record", "replay"} <= set(capsys.readouterr().out.split())
    with pytest.raises(SystemExit) as exited:
        jde.main(["view", "--port", "70000"])
    assert exited.value.code == 2
    assert "not in 0..65535" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        jde.main(["up", "--rate", "-1"])  # still jde up's parser
    assert "jde up" in capsys.readouterr().err


def test_goals_from_the_page_are_checked_before_anything_is_sent() -> None:
    viewer = Viewer(ZenohSettings(robot="r"), threading.Event())
    assert viewer.goal(1.0, 2.0) == {"type": "error", "message": "not connected to the stack yet"}
    viewer.source.session = object()  # nothing may be sent in this test: any use would fail
    viewer.state.set_grid(load_map("small").to_message(1))
    assert "outside the map" in viewer.goal(50.0, 2.0)["message"]
    assert viewer.goal("east", 2.0)["type"] == "error"
    viewer.state.set_tree(TreeReply(schemas=[SchemaInfo(
        name="navigation", kind="actuation", state="SLEPT", alive=False)]))
    assert viewer.goal(8.0, 4.0)["message"] == "the navigation schema is not running"


def test_the_security_rectangle_is_derived_from_vffs_described_parameters():
    """The tree carries VFF's parameters as its describe reply gives them: the reaches and the
    robot's body, from which the rectangle is drawn (0.95 m ahead of a 0.25 m body...)."""
    described = described_vff()
    area = security_rectangle(described, "READY")
    assert area == pytest.approx({"front": 1.2, "back": 0.25, "half_width": 0.32,
                                  "invaded": True})
    bigger = security_rectangle({**described, "robot.radius": 0.4}, "CHECKING")
    assert bigger["front"] == pytest.approx(1.35) and not bigger["invaded"]
    assert security_rectangle({}, "ACTIVE") is None  # no VFF described yet


def described_vff() -> dict:
    """VFF's parameters as its describe reply carries them (the scalars)."""
    return {key: value for key, value in node_params("vff").items()
            if isinstance(value, (bool, int, float, str))}


def test_the_view_draws_the_polygon_the_stack_describes():
    """A robot with a polygon footprint: VFF's parameters (robot.footprint a list of
    corners) go over the describe wire (the schema host's parameters, the checked codec),
    into the tree, and the frame carries the polygon, counter-clockwise, and a rectangle
    sized on it; the disc, the control, stays a disc of its radius."""
    clockwise = [[0.23, -0.21], [-0.23, -0.21], [-0.23, 0.21], [0.23, 0.21]]
    params = {**node_params("vff"), "robot.footprint": clockwise, "robot.radius": 0.22}

    def frame_of(vff_params: dict) -> dict:
        wired = SchemaDescription(name="vff", kind="actuation", period=0.1,
                                  params=_wire_params(vff_params)).encode()
        described = SchemaDescription.decode(wired).params
        tree = TreeReply(schemas=[SchemaInfo(name="vff", kind="actuation", state="READY",
                                             period=0.1, params=described)])
        state = LiveState(KEYS)
        state.feed(KEYS.pose, pose(1.0, 1.0))
        state.set_tree(TreeReply.decode(tree.encode()))
        return render.frame_message(state.snapshot(), state.trail_since(-1, 0), (0.25, 0.25))

    frame = frame_of(params)
    assert frame["robot_footprint"] == [list(c) for c in reversed(clockwise)]  # made CCW
    reach = node_params("vff")["security_front_reach"]
    assert frame["security"]["front"] == pytest.approx(0.23 + reach)
    assert frame["security"]["half_width"] == pytest.approx(
        0.21 + node_params("vff")["security_side_margin"])
    disc = frame_of({**node_params("vff"), "robot.radius": 0.22})
    assert disc["robot_footprint"] == [] and disc["robot_radius"] == pytest.approx(0.22)
    assert disc["security"]["front"] == pytest.approx(0.22 + reach)


def test_the_describe_wire_takes_rows_of_numbers_and_nothing_deeper():
    ok = SchemaDescription(name="vff", kind="actuation", period=0.1,
                           params={"corners": [[0.2, 0.1], [-0.2, 0.1], [0.0, -0.1]]})
    assert SchemaDescription.decode(ok.encode()).params["corners"][2] == [0.0, -0.1]
    for bad in ([[[0.2]]], [["x"]], [[1e300]], [[0.0] * 65]):
        raw = dataclasses.replace(ok, params={"corners": bad}).encode()
        with pytest.raises(MalformedMessage):
            SchemaDescription.decode(raw)
