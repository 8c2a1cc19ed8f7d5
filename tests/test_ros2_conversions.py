"""The ROS 2 ↔ stack rules of ros2_bridge.conversions and ros2_bridge.safety, without ROS; and
the one-line answer of every ROS 2 command when rclpy is not installed."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from robot_interface.messages import LaserScan
from ros2_bridge import cli
from ros2_bridge import conversions as conv
from ros2_bridge.mounting import StaticFrames, add_message
from ros2_bridge.safety import MotorGuard
from tests.conftest import REPO


def scan(**changes):
    fields = dict(stamp=5.0, seq=1, angle_min=-1.0, angle_max=1.0, angle_increment=0.5,
                  range_min=0.1, range_max=4.0, ranges=[1.0, 2.0, 3.0, 2.0, 1.0],
                  pose=(1.0, 2.0, 0.5))
    fields.update(changes)
    return conv.scan_to_stack(**fields)


def test_a_scan_keeps_its_angles_and_marks_what_is_no_echo():
    message = scan(ranges=[math.inf, math.nan, 0.05, 4.5, 2.5])
    assert isinstance(message, LaserScan)
    LaserScan.decode(message.encode())  # the stack's own check accepts it
    assert message.ranges_array().tolist() == [4.0, 4.0, 4.0, 4.0, 2.5]
    assert (message.angle_min, message.angle_increment, message.count) == (-1.0, 0.5, 5)
    assert (message.x, message.y, message.theta, message.stamp) == (1.0, 2.0, 0.5, 5.0)


@pytest.mark.parametrize(("changes", "reason"), [
    ({"angle_increment": 0.0}, "angle_increment must be > 0"),
    ({"angle_increment": -0.5, "angle_max": -3.0}, "angle_increment must be > 0"),
    ({"ranges": [1.0] * 9}, "has 9 ranges"),
    ({"ranges": []}, "0 beams"),
    ({"angle_min": math.nan}, "NaN or inf"),
    ({"range_max": 0.0}, "range_max must be > 0"),
    ({"angle_max": 1.0e6 * 0.5, "ranges": [1.0] * 100_001}, "100001 beams"),
])
def test_a_bad_scan_is_refused_with_its_reason(changes, reason):
    scan()  # the positive control: the unchanged scan passes
    with pytest.raises(conv.BadInput, match=reason):
        scan(**changes)


def test_a_laser_off_centre_is_seen_from_the_robot_centre():
    # A laser 0.5 m ahead of base_link sees a wall 1 m ahead of it: 1.5 m from the centre.
    message = scan(angle_min=-0.1, angle_max=0.1, angle_increment=0.1, ranges=[1.0, 1.0, 1.0],
                   mount=conv.Mount(x=0.5))
    ranges = message.ranges_array()
    middle = round((0.0 - message.angle_min) / message.angle_increment)
    assert ranges[middle] == pytest.approx(1.5, abs=1e-6)
    yawed = scan(mount=conv.Mount(yaw=math.pi / 2))
    assert yawed.angle_min == pytest.approx(-1.0 + math.pi / 2)


def test_the_laser_mounting_from_tf_static():
    frames = StaticFrames()
    level = (0.0, 0.0, 0.0, 1.0)
    frames.add("base_footprint", "base_link", (0.0, 0.0, 0.1), level)
    frames.add("base_link", "laser_mount", (0.2, 0.0, 0.3), level)
    frames.add("laser_mount", "laser", (0.05, 0.1, 0.0), conv.quaternion_of(math.pi / 2))
    expected = (0.25, 0.1, math.pi / 2)  # the chain composed in the plane, heights ignored
    for base in ("base_link", "base_footprint"):
        found = frames.mount(base, "laser")
        assert (found.x, found.y, found.yaw) == pytest.approx(expected)
    assert frames.mount("base_link", "camera") is None  # not linked: the parameters hold
    assert frames.mount("base_link", "base_link") is None  # no transform at all
    frames.add("a", "b", (1.0, 0.0, 0.0), level)
    frames.add("b", "a", (1.0, 0.0, 0.0), level)
    assert frames.mount("base_link", "a") is None  # a loop ends the search
    # A laser 0.5 m ahead (from TF) sees a wall 1 m ahead of it: 1.5 m from the centre.
    frames.add("base_link", "front_laser", (0.5, 0.0, 0.2), level)
    seen = scan(angle_min=-0.1, angle_max=0.1, angle_increment=0.1, ranges=[1.0, 1.0, 1.0],
                mount=frames.mount("base_link", "front_laser"))
    assert seen.ranges_array()[1] == pytest.approx(1.5, abs=1e-6)


@pytest.mark.parametrize(("parent", "rotation", "reason"), [
    ("base_link", (math.sin(0.1), 0.0, 0.0, math.cos(0.1)), "tilted or upside down"),
    ("base_link", (1.0, 0.0, 0.0, 0.0), "tilted or upside down"),  # mounted upside down
    ("base_link", (0.0, 0.0, 0.0, 0.0), "zero quaternion"),
    ("base_link", (0.0, 0.0, math.nan, 1.0), "NaN or inf"),
    ("", (0.0, 0.0, 0.0, 1.0), "two frames needed"),
])
def test_a_static_transform_the_plane_cannot_use_is_refused(parent, rotation, reason):
    frames = StaticFrames()
    with pytest.raises(conv.BadInput, match=reason):
        frames.add(parent, "laser", (0.1, 0.0, 0.0), rotation)
    assert frames.mount("base_link", "laser") is None


def test_a_tf_message_fills_the_frames_and_says_what_it_refused():
    """tf2_msgs has no wheel: its TFMessage is stood in for, its transforms are the real
    geometry_msgs ones."""
    from types import SimpleNamespace
    geometry = pytest.importorskip("geometry_msgs.msg")
    good, tilted = geometry.TransformStamped(), geometry.TransformStamped()
    for stamped, child in ((good, "laser"), (tilted, "tilted_laser")):
        stamped.header.frame_id, stamped.child_frame_id = "base_link", child
        stamped.transform.translation.x = 0.3
        stamped.transform.rotation.w = 1.0
    tilted.transform.rotation.y, tilted.transform.rotation.w = math.sin(0.2), math.cos(0.2)
    frames = StaticFrames()
    refused = add_message(frames, SimpleNamespace(transforms=[good, tilted]))
    assert [str(error) for error in refused] == [
        "static transform 'base_link' → 'tilted_laser' is tilted or upside down: only a "
        "level laser scans the plane"]
    assert frames.mount("base_link", "laser") == conv.Mount(0.3, 0.0, 0.0)
    assert frames.mount("base_link", "tilted_laser") is None


def test_wide_beams_are_split_to_the_stack_bound():
    message = scan(angle_min=-math.pi, angle_max=math.pi / 2, angle_increment=math.pi / 2,
                   ranges=[1.0, 1.0, 1.0, 1.0])
    assert message.angle_increment <= conv.MAX_STACK_INCREMENT
    LaserScan.decode(message.encode())


def test_the_stack_scan_goes_back_to_ros_with_inf_for_no_echo():
    angle_min, angle_max, increment, ranges = conv.stack_scan_ranges(scan(ranges=[1, 9, 3, 2, 1]))
    assert (angle_min, angle_max, increment) == (-1.0, 1.0, 0.5)
    assert ranges.tolist() == [1.0, math.inf, 3.0, 2.0, 1.0]


def test_odometry_heading_and_bad_values():
    q = conv.quaternion_of(2.0)
    pose = conv.odometry_to_pose(stamp=1.0, x=1.0, y=2.0, orientation=q, v=0.3, lateral=0.0,
                                 w=0.1)
    assert pose.theta == pytest.approx(2.0) and (pose.v, pose.w) == (0.3, 0.1)
    for bad in ({"x": math.nan}, {"v": math.inf}, {"orientation": (0, 0, 0, 0)}):
        fields = dict(stamp=1.0, x=1.0, y=2.0, orientation=q, v=0.3, lateral=0.0, w=0.1)
        fields.update(bad)
        with pytest.raises(conv.BadInput):
            conv.odometry_to_pose(**fields)


def test_a_localiser_corrects_the_odometry():
    # AMCL says the robot is at (5, 5, pi/2) while the odometry says (1, 0, 0).
    correction = conv.map_correction((5.0, 5.0, math.pi / 2), (1.0, 0.0, 0.0))
    assert conv.compose(correction, (1.0, 0.0, 0.0)) == pytest.approx((5.0, 5.0, math.pi / 2))
    # One metre further along the odometry's x is one metre further along the map's y.
    assert conv.compose(correction, (2.0, 0.0, 0.0)) == pytest.approx((5.0, 6.0, math.pi / 2))


def test_commands_stay_within_the_robot_limits():
    assert conv.limit_command(5.0, -9.0, 2.0, 3.0) == (2.0, -3.0)
    assert conv.limit_command(0.5, 0.1, 2.0, 3.0) == (0.5, 0.1)
    assert conv.limit_command(math.nan, 0.1, 2.0, 3.0) == (0.0, 0.0)


def test_an_occupancy_grid_both_ways_and_a_bad_one():
    data = np.array([[0, 100, -1], [70, 10, 0]], np.int8)
    grid = conv.grid_to_stack(name="/map", version=3, resolution=0.1, width=3, height=2,
                              origin=(1.0, 2.0, 0.0), data=data.reshape(-1).tolist())
    assert grid.cells_array().tolist() == [[0, 1, 2], [1, 0, 0]]
    assert conv.stack_to_grid_data(grid).tolist() == [0, 100, -1, 100, 0, 0]
    with pytest.raises(conv.BadInput, match="5 cells, width × height is 3×2 = 6"):
        conv.grid_to_stack(name="/map", version=3, resolution=0.1, width=3, height=2,
                           origin=(1.0, 2.0, 0.0), data=[0] * 5)
    with pytest.raises(conv.BadInput, match="rotated"):
        conv.grid_to_stack(name="/map", version=3, resolution=0.1, width=3, height=2,
                           origin=(1.0, 2.0, 0.3), data=[0] * 6)


def test_goals_in_the_map_frame_only_and_finite():
    assert conv.goal_from_pose("map", 1.0, 2.0, ("map", "odom")) == (1.0, 2.0)
    with pytest.raises(conv.BadInput, match="frame 'base_link'"):
        conv.goal_from_pose("base_link", 1.0, 2.0, ("map", "odom"))
    with pytest.raises(conv.BadInput, match="NaN"):
        conv.goal_from_pose("map", math.nan, 2.0, ("map", "odom"))


def test_the_guard_holds_the_robot_for_each_reason():
    guard = MotorGuard(lease_s=0.3, stale_s=0.5)
    assert guard.command(0.5, 0.0, 0.0) == (0.0, 0.0) and "runtime" in guard.reason
    guard.runtime(True)
    assert guard.command(0.5, 0.0, 0.0) == (0.0, 0.0) and "laser" in guard.reason
    guard.heard("laser", 0.0)
    guard.heard("pose", 0.0)
    assert guard.command(0.5, 0.1, 0.1) == (0.5, 0.1) and guard.reason == ""
    assert not guard.tick(0.35)  # within the lease
    assert guard.tick(0.41) and "lease" in guard.reason  # lease over: one stop ...
    assert not guard.tick(0.45)  # ... only once
    guard.heard("laser", 0.5)
    guard.heard("pose", 0.5)
    assert guard.command(0.5, 0.1, 0.5) == (0.5, 0.1)
    guard.heard("pose", 1.0)
    assert guard.command(0.5, 0.1, 1.05) == (0.0, 0.0) and "laser is silent" in guard.reason


def test_without_rclpy_every_ros2_command_says_what_to_install(tmp_path):
    hidden = tmp_path / "rclpy"
    hidden.mkdir()
    (hidden / "__init__.py").write_text("raise ImportError('hidden by the test')\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), str(REPO)]))
    for command in cli.COMMANDS:
        done = subprocess.run([sys.executable, "-m", "bringup.jde", "ros2", command],
                              env=env, capture_output=True, text=True, timeout=60)
        assert done.returncode == 2, done.stderr
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and "pip install 'jde-nav[ros2]'" in lines[0]
    helped = subprocess.run([sys.executable, "-m", "bringup.jde", "ros2", "robot", "--help"],
                            env=env, capture_output=True, text=True, timeout=60)
    assert helped.returncode == 0 and "--cmd-vel" in helped.stdout  # help needs no ROS


def test_under_secrets_the_bridges_run_as_the_simulator_and_the_operator():
    from bringup.secure import role_of
    from jde_runtime.security import acl
    from supervisor.supervision import ProcessSpec
    assert role_of(ProcessSpec("ros2", "ros2_bridge.robot")) == acl.SIM
    assert role_of(ProcessSpec("ros2-expose", "ros2_bridge.expose")) == acl.OPERATOR_ROLE
    assert role_of(ProcessSpec("record", "viewer.record")) == acl.OBSERVER  # the control


@pytest.mark.parametrize(("argv", "reason"), [
    (["--lease", "nan"], "--lease: 'nan' is not a finite number"),
    (["--laser-offset", "0.1", "a", "0"], "--laser-offset: 'a' is not a number"),
    (["--bogus"], "unrecognized arguments: --bogus"),
])
def test_bad_arguments_of_jde_ros2_robot_get_one_line(capsys, argv, reason):
    from ros2_bridge import robot_args
    assert robot_args.build_parser().parse_args(["--lease", "0.2"]).lease == 0.2  # control
    with pytest.raises(SystemExit) as stopped:
        robot_args.build_parser().parse_args(argv)
    lines = capsys.readouterr().err.strip().splitlines()
    assert stopped.value.code == 2 and len(lines) == 1 and reason in lines[0]
