"""``jde ros2 robot`` against real rclpy nodes: a driver's /scan, /odom and /map reach the stack
as its laser, pose and map; the runtime's commands reach /cmd_vel within the robot's limits;
and the robot gets a zero Twist within the lease when commands stop, when the runtime is
SIGKILLed, when /scan goes silent and when the bridge is stopped."""

from __future__ import annotations

import importlib.util
import math
import signal
import time
from collections.abc import Iterator

import numpy as np
import pytest
import zenoh

pytest.importorskip("rclpy", reason="the ros2 extra is not installed (pip install -e '.[ros2]')")

from jde_runtime.wire.keys import Keys  # noqa: E402
from tests.conftest import Processes, wait_until  # noqa: E402
from tests.ros2_rig import (  # noqa: E402
    INPUTS_S,
    LEASE_S,
    START_S,
    TICK_S,
    Bridged,
    FakeRobot,
    Latest,
    Runtime,
    driving,
    next_domain,
    robot_on_bridge,
    ros_node,
    served_map,
    start_bridge,
)

SLACK_S = 0.35  # delivery and scheduling on a loaded 2-core machine


@pytest.fixture
def domain() -> int:
    return next_domain()


@pytest.fixture
def latest(client: zenoh.Session, robot: str) -> Iterator[Latest]:
    listener = Latest(client, Keys(robot))
    yield listener
    listener.close()


@pytest.fixture
def bridged(processes: Processes, domain: int, client: zenoh.Session,
            robot: str) -> Iterator[Bridged]:
    """:func:`robot_on_bridge` for a test driving through its own commands."""
    with robot_on_bridge(processes, domain, client, Keys(robot)) as started:
        yield started


def start_driving(fake: FakeRobot, commands: Runtime, timeout: float = 20.0) -> None:
    """Send the commands until the robot drives."""
    commands.sending.set()
    began = time.monotonic()
    wait_until(lambda: driving(fake, began), timeout, what="driving")


def test_driver_topics_become_the_stack_robot(processes: Processes, domain: int,
                                              client: zenoh.Session, robot: str,
                                              latest: Latest) -> None:
    keys = Keys(robot)
    ranges = [2.0] * 181
    ranges[10], ranges[20], ranges[30], ranges[40] = math.inf, math.nan, 0.05, 9.0
    start_bridge(processes, domain)
    with ros_node(domain) as node:
        fake = FakeRobot(node, ranges=lambda: ranges)
        fake.pose = (2.0, 1.0, 0.3)
        grid = np.zeros((10, 20), np.int8)
        grid[0, :], grid[9, 5:8], grid[4, 4] = 100, -1, 70
        from nav_msgs.msg import OccupancyGrid as RosGrid
        msg = RosGrid()
        msg.header.frame_id = "map"
        msg.info.resolution, msg.info.width, msg.info.height = 0.1, 20, 10
        msg.info.origin.position.x, msg.info.origin.position.y = -1.0, -0.5
        msg.info.origin.orientation.w = 1.0
        msg.data = grid.reshape(-1).tolist()
        fake.map_pub.publish(msg)
        wait_until(lambda: keys.laser in latest.values and keys.clock in latest.values,
                   START_S, what="the stack's laser and clock from the bridge")
        scan = latest.values[keys.laser]
        seen = scan.ranges_array()
        assert scan.count == 181 and scan.range_max == pytest.approx(8.0)
        assert scan.angle_min == pytest.approx(-math.pi / 2, abs=1e-6)
        assert scan.angle_increment == pytest.approx(math.pi / 180, rel=1e-6)
        assert all(seen[i] == pytest.approx(8.0) for i in (10, 20, 30, 40))  # no echo
        assert np.delete(seen, [10, 20, 30, 40]) == pytest.approx(2.0)
        assert (scan.x, scan.y, scan.theta) == pytest.approx((2.0, 1.0, 0.3), abs=1e-6)
        clock = latest.values[keys.clock]
        assert abs(clock.stamp - time.time()) < 2.0  # the ROS clock (here the system's)
        assert clock.stamp - 2.0 < scan.stamp <= clock.stamp + 0.5  # the clock ticks at 50 Hz
        pose = latest.values[keys.pose]
        assert (pose.x, pose.y, pose.theta) == pytest.approx((2.0, 1.0, 0.3), abs=1e-6)

        served_grid = wait_until(lambda: served_map(client, keys), 20.0,
                                 what="the map served from /map")
        cells = served_grid.cells_array()
        assert (served_grid.width, served_grid.height) == (20, 10)
        assert (served_grid.origin_x, served_grid.origin_y) == (-1.0, -0.5)
        assert (cells[0] == 1).all() and (cells[9, 5:8] == 2).all() and cells[4, 4] == 1
        assert cells[5, 5] == 0 and cells[9, 4] == 0
    # Without tf2_msgs (no wheel of it here) the laser's mounting is the parameters': said once.
    notice = "tf2_msgs is not importable: the laser's mounting is the laser_x, laser_y"
    assert (notice in processes.log("ros2")) == (importlib.util.find_spec("tf2_msgs") is None)


def test_commands_reach_cmd_vel_and_stop_when_held_or_the_lease_runs_out(
        processes: Processes, bridged: Bridged) -> None:
    fake, runtime, _bridge = bridged
    runtime.command = (5.0, -9.0)  # beyond the robot's 2 m/s and 3 rad/s
    runtime.sending.set()
    began = time.monotonic()
    wait_until(lambda: driving(fake, began), 20.0, what="a Twist from the stack")
    _t, v, w = next(item for item in fake.cmd.since(began) if item[1] != 0.0)
    assert (v, w) == (2.0, -3.0)
    # The runtime holds the motors (its own stop): forwarded at once, not at the lease.
    runtime.command = (0.0, 0.0)
    held = time.monotonic()
    wait_until(lambda: fake.cmd.first_stop_after(held), 5.0, what="the runtime's stop")
    assert fake.cmd.first_stop_after(held) - held < LEASE_S
    runtime.command = (0.4, 0.2)
    resumed = time.monotonic()
    wait_until(lambda: driving(fake, resumed), 5.0, what="driving again")
    runtime.sending.clear()
    stopped = time.monotonic()
    wait_until(lambda: fake.cmd.first_stop_after(stopped), 5.0, what="a zero Twist")
    assert fake.cmd.first_stop_after(stopped) - stopped <= LEASE_S + TICK_S + SLACK_S
    time.sleep(LEASE_S)
    last = fake.cmd.since(stopped)[-1]
    assert last[1:] == (0.0, 0.0)
    assert "robot held still: no motor command" in processes.log("ros2")


def test_a_sigkilled_runtime_stops_the_robot(processes: Processes, domain: int,
                                             client: zenoh.Session, robot: str) -> None:
    keys = Keys(robot)
    runtime_process = processes.start("runtime", "jde_runtime.transport.runtime_service",
                                      "--external-router")
    with robot_on_bridge(processes, domain, client, keys, token=False) as (
            fake, commands, _bridge):  # the real runtime holds the token
        start_driving(fake, commands, 30.0)  # through the real runtime
        runtime_process.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        wait_until(lambda: fake.cmd.first_stop_after(killed), 5.0, what="a zero Twist")
        assert fake.cmd.first_stop_after(killed) - killed <= LEASE_S + SLACK_S
        time.sleep(0.5)  # commands still come (on a dead runtime's key): held
        after = fake.cmd.since(fake.cmd.first_stop_after(killed))
        assert len(after) >= 2 and all(v == 0.0 and w == 0.0 for _t, v, w in after)
    assert "robot held still: the runtime is not running" in processes.log("ros2")


def test_a_silent_scan_holds_the_robot_until_it_speaks_again(
        processes: Processes, bridged: Bridged) -> None:
    fake, runtime, _bridge = bridged
    start_driving(fake, runtime)
    fake.scanning = False
    silent = time.monotonic()
    wait_until(lambda: fake.cmd.first_stop_after(silent), 5.0, what="a zero Twist")
    assert fake.cmd.first_stop_after(silent) - silent <= INPUTS_S + TICK_S + SLACK_S
    time.sleep(0.5)
    after = fake.cmd.since(fake.cmd.first_stop_after(silent))
    assert len(after) >= 3 and all(v == 0.0 for _t, v, _w in after)
    fake.scanning = True  # the positive control: it drives again
    resumed = time.monotonic()
    wait_until(lambda: driving(fake, resumed), 5.0, what="driving again")
    log = processes.log("ros2")
    assert "robot held still: the laser is silent" in log and "driven by the stack" in log


def test_stopping_the_bridge_sends_a_zero_twist(processes: Processes, bridged: Bridged) -> None:
    fake, runtime, bridge = bridged
    start_driving(fake, runtime)
    bridge.send_signal(signal.SIGTERM)
    stopped = time.monotonic()
    assert bridge.wait(10.0) == 0
    stop = wait_until(lambda: fake.cmd.first_stop_after(stopped), 3.0,
                      what="the bridge's last zero Twist")
    assert stop - stopped <= LEASE_S + SLACK_S
    assert "robot stopped: the bridge is stopping" in processes.log("ros2")


def test_stamped_commands_carry_the_stamp_of_their_data(processes: Processes, domain: int,
                                                        client: zenoh.Session, robot: str,
                                                        latest: Latest) -> None:
    keys = Keys(robot)
    start_bridge(processes, domain, "--stamped")
    runtime = Runtime(client, keys)
    try:
        with ros_node(domain) as node:
            fake = FakeRobot(node, stamped=True)
            stamped = fake.stamped
            wait_until(lambda: keys.clock in latest.values, START_S, what="the bridge")
            # Each command stamped with the latest stack time, as a driver stamps with its scan's.
            runtime.stamp = lambda: latest.values[keys.clock].stamp
            runtime.sending.set()
            wait_until(lambda: any(m.twist.linear.x for m in stamped), 20.0,
                       what="a TwistStamped that drives")
    finally:
        runtime.close()
    moving = next(m for m in stamped if m.twist.linear.x)
    assert moving.header.frame_id == "base_link"
    carried = moving.header.stamp.sec + moving.header.stamp.nanosec * 1e-9
    assert min(abs(carried - sent) for sent in runtime.stamps) < 1e-6
    assert (moving.twist.linear.x, moving.twist.angular.z) == (0.4, 0.2)


def test_the_ros_clock_and_a_localiser_make_the_stack_time_and_pose(
        processes: Processes, domain: int, client: zenoh.Session, robot: str,
        latest: Latest) -> None:
    """use_sim_time: /clock (a simulator's) is the stack's clock and the scans' time line; a
    localiser's pose (AMCL's PoseWithCovarianceStamped) corrects the odometry onto the map."""
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from rosgraph_msgs.msg import Clock as RosClock

    from tests.ros2_rig import reliable
    keys = Keys(robot)
    start_bridge(processes, domain, "--pose-topic", "/amcl_pose", "--ros-args", "-p",
                 "use_sim_time:=true")
    sim_time = [100.0]
    with ros_node(domain) as node:
        clock_pub = node.create_publisher(RosClock, "/clock", reliable())

        def tick() -> None:
            sim_time[0] += 0.01
            sec, nanosec = divmod(round(sim_time[0] * 1e9), 1_000_000_000)
            clock_pub.publish(RosClock(clock=Time(sec=sec, nanosec=nanosec)))

        node.create_timer(0.01, tick)
        fake = FakeRobot(node)
        wall_stamped = fake.scan_message

        def sim_stamped():  # the driver stamps with the simulator's clock, as Gazebo's do
            msg = wall_stamped()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(
                round(sim_time[0] * 1e9), 1_000_000_000)
            return msg

        fake.scan_message = sim_stamped
        wait_until(lambda: keys.laser in latest.values and keys.clock in latest.values
                   and latest.values[keys.clock].stamp > 100.0, START_S,
                   what="the stack's clock on /clock")
        clock = latest.values[keys.clock]
        assert 100.0 < clock.stamp < sim_time[0] + 0.1  # sim time, not the wall's 1.8e9 s
        wait_until(lambda: latest.values[keys.laser].stamp > 100.0, 10.0, what="a sim scan")
        assert abs(latest.values[keys.laser].stamp - sim_time[0]) < 1.0
        # AMCL says the robot is at (5, 5, pi/2) on the map where the odometry says (1.5,
        # 1.5, 0): the stack's pose is the localiser's, and the odometry moves it from there.
        fake.pose = (1.5, 1.5, 0.0)
        amcl = node.create_publisher(PoseWithCovarianceStamped, "/amcl_pose", reliable())
        located = PoseWithCovarianceStamped()
        located.header.frame_id = "map"
        located.pose.pose.position.x, located.pose.pose.position.y = 5.0, 5.0
        located.pose.pose.orientation.z = math.sin(math.pi / 4)
        located.pose.pose.orientation.w = math.cos(math.pi / 4)
        wait_until(lambda: amcl.get_subscription_count(), 10.0, what="the bridge's pose topic")
        amcl.publish(located)
        wait_until(lambda: latest.values[keys.pose].x == pytest.approx(5.0, abs=1e-3),
                   10.0, what="the localised pose")
        fake.pose = (2.5, 1.5, 0.0)  # 1 m along the odometry's x: the map's y
        wait_until(lambda: latest.values[keys.pose].y == pytest.approx(6.0, abs=1e-3), 10.0,
                   what="the odometry moving the localised pose")
        pose = latest.values[keys.pose]
        assert (pose.x, pose.theta) == pytest.approx((5.0, math.pi / 2), abs=1e-3)
