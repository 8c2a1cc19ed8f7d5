"""The ROS 2 bridges in a secure stack (the router with the users and the role ACL): ``jde ros2
robot`` under the simulator's role serves the laser and the map and drives /cmd_vel from the
runtime's key only; ``jde ros2 expose`` under the operator role turns /goal_pose into the
operator's request, under the observer role (``--no-goals``) it shows the stack to ROS and
sends no goal, and an observer-role expose that tries to is stopped by the router."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy", reason="the ros2 extra is not installed (pip install -e '.[ros2]')")

import re  # noqa: E402

from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import LaserScan as RosScan  # noqa: E402

from bringup.secure import role_of  # noqa: E402
from jde_runtime.security import acl  # noqa: E402
from jde_runtime.wire.runtime_messages import ActivationRequest, MotorCommand  # noqa: E402
from robot_interface.messages import LaserScan, OccupancyGrid  # noqa: E402
from supervisor.supervision import ProcessSpec  # noqa: E402
from tests.conftest import wait_until  # noqa: E402
from tests.ros2_rig import FakeRobot, next_domain, reliable, ros_env, ros_node  # noqa: E402
from tests.secure_stack import SecureStack  # noqa: E402


def test_the_bridges_work_under_their_roles_and_no_other_drives(tmp_path: Path) -> None:
    secure = SecureStack(tmp_path)
    domain = next_domain()
    bridge_role = role_of(ProcessSpec("ros2", "ros2_bridge.robot"))
    expose_role = role_of(ProcessSpec("ros2-expose", "ros2_bridge.expose"))
    assert (bridge_role, expose_role) == (acl.SIM, acl.OPERATOR_ROLE)
    keys = secure.keys
    try:
        secure.start_runtime()
        secure.start("ros2", "ros2_bridge.robot", role=bridge_role, env=ros_env(domain))
        # Beside the robot, as jde up --ros2 robot --ros2 expose runs it: its topics under /jde.
        secure.start("expose", "ros2_bridge.expose", "--ros-args", "-r", "__ns:=/jde", "-p",
                     "publish_tf:=false", role=expose_role, env=ros_env(domain))
        observer = secure.session(acl.OBSERVER)
        scans: list[LaserScan] = []
        requests: list[ActivationRequest] = []
        subscribers = [
            observer.declare_subscriber(keys.laser, lambda s: scans.append(
                LaserScan.decode(s.payload.to_bytes()))),
            observer.declare_subscriber(keys.runtime_request, lambda s: requests.append(
                ActivationRequest.decode(s.payload.to_bytes())))]
        with ros_node(domain) as node:
            fake = FakeRobot(node)
            wait_until(lambda: scans, 60.0, what="the bridge's laser under the sim role")
            fake.map_pub.publish(_grid())
            wait_until(lambda: any(r.ok for r in observer.get(keys.map, timeout=2.0)), 20.0,
                       what="the map served under the sim role")
            reply = next(r for r in observer.get(keys.map, timeout=2.0) if r.ok)
            assert OccupancyGrid.decode(reply.ok.payload.to_bytes()).width == 4
            # Only the runtime's role may put the gated command: an operator's is dropped by
            # the router, the runtime's drives (the positive control).
            operator, runtime = secure.session(acl.OPERATOR_ROLE), secure.session(acl.RUNTIME)
            began = time.monotonic()
            for _ in range(10):
                operator.put(keys.motors, MotorCommand(v=0.5, w=0.0, source="vff").encode())
                time.sleep(0.05)
            assert not any(v for _t, v, _w in fake.cmd.since(began))
            for _ in range(40):
                runtime.put(keys.motors, MotorCommand(v=0.5, w=0.0, source="vff").encode())
                time.sleep(0.05)
                if any(v for _t, v, _w in fake.cmd.since(began)):
                    break
            assert any(v == 0.5 for _t, v, _w in fake.cmd.since(began))
            # expose, under the operator role, sends rviz2's goal as the operator.
            goals = node.create_publisher(PoseStamped, "/goal_pose", reliable())
            wait_until(lambda: goals.get_subscription_count(), 20.0, what="expose's goals")
            wait_until(lambda: "(4×3) on /jde/map" in secure.processes.log("expose") or None, 20.0,
                       what="expose's map (a goal is checked against it)")
            goal = PoseStamped()
            goal.header.frame_id = "map"
            goal.pose.position.x, goal.pose.position.y = 0.25, 0.15
            goals.publish(goal)
            wait_until(lambda: requests, 10.0, what="the operator's request from /goal_pose")
        for subscriber in subscribers:
            subscriber.undeclare()
    finally:
        secure.close()
    assert (requests[0].target, requests[0].params["goal_x"]) == ("navigation", 0.25)


def test_an_observer_expose_shows_the_stack_and_sends_no_goal(tmp_path: Path) -> None:
    """Three exposes on one stack: read only under the observer role (``--no-goals``: its
    topics published, no goal taken from /goal_pose), an observer-role expose that takes goals
    anyway (on /rogue_goal: its goals are dropped by the router), and the operator's (on
    /goal_pose: its goals reach the runtime, the positive control). Goals are told apart by
    their destination (as a user reads them)."""
    secure = SecureStack(tmp_path)
    domain = next_domain()
    keys = secure.keys
    beside = ("-p", "publish_tf:=false")
    try:
        secure.start_runtime()
        secure.start("ros2", "ros2_bridge.robot", role=acl.SIM, env=ros_env(domain))
        secure.start("reader", "ros2_bridge.expose", "--no-goals", "--ros-args", "-r",
                     "__ns:=/reader", *beside, role=acl.OBSERVER, env=ros_env(domain))
        secure.start("rogue", "ros2_bridge.expose", "--ros-args", "-r", "__ns:=/rogue",
                     *beside, "-p", "goal_topic:=/rogue_goal", role=acl.OBSERVER,
                     env=ros_env(domain))
        secure.start("operator", "ros2_bridge.expose", "--ros-args", "-r", "__ns:=/jde",
                     *beside, role=acl.OPERATOR_ROLE, env=ros_env(domain))
        observer = secure.session(acl.OBSERVER)
        requests: list[ActivationRequest] = []
        subscriber = observer.declare_subscriber(keys.runtime_request, lambda s: requests.append(
            ActivationRequest.decode(s.payload.to_bytes())))
        with ros_node(domain) as node:
            fake = FakeRobot(node)
            fake.map_pub.publish(_grid())
            read: list[RosScan] = []
            node.create_subscription(RosScan, "/reader/scan", read.append,
                                     qos_profile_sensor_data)
            # Publishing works under the observer role: the stack's scan on the reader's /scan.
            wait_until(lambda: read, 60.0, what="the stack's scan from the observer's expose")
            assert read[-1].header.frame_id and len(read[-1].ranges) == 181
            takers = {label: node.create_publisher(PoseStamped, topic, reliable())
                      for label, topic in (("rogue", "/rogue_goal"), ("operator", "/goal_pose"))}
            for label, space in (("rogue", "rogue"), ("operator", "jde")):
                wait_until(lambda label=label: takers[label].get_subscription_count(), 30.0,
                           what=f"{label}'s goal subscription")
                wait_until(lambda label=label, space=space: f"(4×3) on /{space}/map" in
                           secure.log(label) or None, 30.0, what=f"{label}'s map")
            # The reader takes no goal at all: the operator alone listens on /goal_pose.
            assert takers["operator"].get_subscription_count() == 1
            assert "read only" in secure.log("reader")
            for number in range(2):
                for label, x in (("rogue", 0.35), ("operator", 0.25)):
                    goal = PoseStamped()
                    goal.header.frame_id = "map"
                    goal.pose.position.x, goal.pose.position.y = x, 0.15
                    takers[label].publish(goal)
                    # Each says it sent the goal, after its put: the rogue's was put before
                    # the operator's goal was even published.
                    wait_until(lambda label=label, number=number: len(re.findall(
                        r"goal \S+ from /", secure.log(label))) > number or None, 20.0,
                        what=f"{label}'s goal {number + 1}")
                wait_until(lambda number=number: len(requests) > number, 20.0,
                           what=f"the operator's request {number + 1}")
        subscriber.undeclare()
    finally:
        secure.close()
    assert [r.params["goal_x"] for r in requests] == [0.25, 0.25]  # none of the rogue's 0.35
    assert not re.search(r"goal \S+ from", secure.log("reader"))


def _grid():
    from nav_msgs.msg import OccupancyGrid as RosGrid
    grid = RosGrid()
    grid.header.frame_id = "map"
    grid.info.resolution, grid.info.width, grid.info.height = 0.1, 4, 3
    grid.info.origin.orientation.w = 1.0
    grid.data = [0] * 12
    return grid
