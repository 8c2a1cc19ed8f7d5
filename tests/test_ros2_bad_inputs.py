"""Bad input from the ROS side, each published by a real rclpy publisher to ``jde ros2 robot``:
a scan with a zero or negative increment, with more than 100 000 beams, with ranges that do not
match its angles; an odometry with NaN or inf; an occupancy grid whose data is not width ×
height. Each gets a one-line warning and is dropped, nothing dies, and while the robot's inputs
are unusable it is held still (then driven again once they are good: the positive control).
Bad goals are in test_ros2_expose.py."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import pytest
import zenoh

pytest.importorskip("rclpy", reason="the ros2 extra is not installed (pip install -e '.[ros2]')")

from nav_msgs.msg import OccupancyGrid as RosGrid  # noqa: E402

from jde_runtime.wire.keys import Keys  # noqa: E402
from tests.conftest import Processes, wait_until  # noqa: E402
from tests.ros2_rig import (  # noqa: E402
    INPUTS_S,
    TICK_S,
    driving,
    next_domain,
    robot_on_bridge,
    served_map,
)

HELD_WITHIN_S = INPUTS_S + TICK_S + 0.4  # the input timeout, a tick, delivery


def zero_increment(msg) -> None:
    msg.angle_increment = 0.0


def negative_increment(msg) -> None:
    msg.angle_min, msg.angle_max = msg.angle_max, msg.angle_min
    msg.angle_increment = -msg.angle_increment


def too_many_beams(msg) -> None:
    msg.angle_min, msg.angle_increment = -math.pi, 2 * math.pi / 100_001
    msg.angle_max = msg.angle_min + msg.angle_increment * 100_000
    msg.ranges = [1.0] * 100_001


def ranges_not_angles(msg) -> None:
    msg.ranges = list(msg.ranges) * 2


def nan_position(msg) -> None:
    msg.pose.pose.position.x = math.nan


def inf_heading(msg) -> None:
    msg.pose.pose.orientation.z = math.inf


SCAN_FAULTS: list[tuple[Callable, str]] = [
    (zero_increment, "angle_increment must be > 0 rad, got 0"),
    (negative_increment, "angle_increment must be > 0 rad"),  # the same kind: one line
    (too_many_beams, "scan has 100001 beams, expected 1 to 100000"),
    (ranges_not_angles, "scan has 362 ranges but its angles"),
]
ODOM_FAULTS: list[tuple[Callable, str]] = [(nan_position, "odometry holds NaN or inf"),
                                           (inf_heading, "odometry holds NaN or inf")]


def test_bad_ros_inputs_are_dropped_with_a_warning_and_hold_the_robot(
        processes: Processes, client: zenoh.Session, robot: str) -> None:
    keys = Keys(robot)
    with robot_on_bridge(processes, next_domain(), client, keys) as (fake, runtime, bridge):
        runtime.sending.set()
        for fault, attribute in [(f, "scan_fault") for f, _ in SCAN_FAULTS] + \
                                [(f, "odom_fault") for f, _ in ODOM_FAULTS]:
            began = time.monotonic()
            wait_until(lambda began=began: driving(fake, began), 10.0,
                       what=f"driving before {fault.__name__}")
            setattr(fake, attribute, fault)
            spoiled = time.monotonic()
            stop = wait_until(lambda spoiled=spoiled: fake.cmd.first_stop_after(spoiled),
                              5.0, what=f"a zero Twist for {fault.__name__}")
            assert stop - spoiled <= HELD_WITHIN_S, fault.__name__
            time.sleep(0.3)
            assert not driving(fake, stop), f"driven on {fault.__name__} inputs"
            setattr(fake, attribute, None)
        # The map: a grid whose data is not width × height is not served; a good one is.
        bad = RosGrid()
        bad.header.frame_id = "map"
        bad.info.resolution, bad.info.width, bad.info.height = 0.1, 4, 3
        bad.info.origin.orientation.w = 1.0
        bad.data = [0] * 11
        fake.map_pub.publish(bad)
        wait_until(lambda: "map data has 11 cells" in processes.log("ros2"), 10.0,
                   what="the bad map's warning")
        replies = list(client.get(keys.map, timeout=2.0))
        assert replies and all(reply.ok is None for reply in replies)  # no map served
        good = RosGrid()
        good.header.frame_id = "map"
        good.info = bad.info
        good.data = [0] * 12
        fake.map_pub.publish(good)

        grid = wait_until(lambda: served_map(client, keys), 10.0, what="the good map served")
        assert (grid.width, grid.height) == (4, 3)
        assert bridge.poll() is None  # nothing died
    log = processes.log("ros2")
    for _fault, reason in SCAN_FAULTS + ODOM_FAULTS:
        assert reason in log, reason
    warnings = [line for line in log.splitlines() if "dropped bad ROS message" in line]
    # Rate-limited per topic and kind of problem (increment, beams, ranges, odometry): a few
    # lines for seconds of bad messages at 10-20 Hz, not one per message.
    assert 4 <= len(warnings) <= 10, warnings
    assert "Traceback" not in log
