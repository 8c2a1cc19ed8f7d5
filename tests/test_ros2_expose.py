"""``jde ros2 expose`` seen from rclpy: the simulated robot's /scan (the stack's own ranges),
/odom, /map and /diagnostics with their frames and stamps; /goal_pose goals reach the runtime
as the operator's wake of Navigation, bad ones are refused with a warning; and (slow) a goal
from rclpy drives the whole stack's robot to arrival, with its /plan."""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

pytest.importorskip("rclpy", reason="the ros2 extra is not installed (pip install -e '.[ros2]')")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import OccupancyGrid as RosGrid  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from nav_msgs.msg import Path as RosPath
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import LaserScan as RosScan  # noqa: E402
from std_msgs.msg import Empty  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from bringup.secure import as_role  # noqa: E402
from harness.processes import REPO, free_port  # noqa: E402
from jde_runtime.security import acl  # noqa: E402
from jde_runtime.security.credentials import create  # noqa: E402
from jde_runtime.transport.zenoh_session import ZenohSettings, open_session  # noqa: E402
from jde_runtime.wire.keys import Keys  # noqa: E402
from jde_runtime.wire.runtime_messages import ActivationRequest  # noqa: E402
from maps import load_map  # noqa: E402
from operator_tools.goal_follower import new_goal, put_goal  # noqa: E402
from robot_interface.messages import LaserScan, OccupancyGrid, Pose  # noqa: E402
from ros2_bridge import conversions as conv  # noqa: E402
from schemas.navigation_messages import NavigationStatus  # noqa: E402
from supervisor.supervision import stop_processes  # noqa: E402
from tests.conftest import Processes, wait_until  # noqa: E402
from tests.ros2_rig import latched, next_domain, reliable, ros_env, ros_node  # noqa: E402

START_S = 60.0
GOAL = (8.5, 6.5)  # the small map's second room


class Heard:
    """Every message of some ROS topics, with the ROS time it arrived at."""

    def __init__(self, node, topics: dict[str, tuple[type, object]]) -> None:
        self.node = node
        self.lock = threading.Lock()
        self.items: dict[str, list[tuple[float, object]]] = {topic: [] for topic in topics}
        for topic, (kind, qos) in topics.items():
            node.create_subscription(kind, topic, self._on(topic), qos)

    def _on(self, topic: str):
        def receive(msg) -> None:
            with self.lock:
                self.items[topic].append((self.node.get_clock().now().nanoseconds * 1e-9, msg))
        return receive

    def last(self, topic: str):
        with self.lock:
            return self.items[topic][-1] if self.items[topic] else None


def stamp_of(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


TOPICS = {"/scan": (RosScan, qos_profile_sensor_data), "/odom": (Odometry, reliable()),
          "/map": (RosGrid, latched()), "/diagnostics": (DiagnosticArray, reliable()),
          "/plan": (RosPath, latched()), "/markers": (MarkerArray, reliable())}


def test_expose_shows_the_simulated_robot_and_takes_goals(processes: Processes,
                                                          client: zenoh.Session,
                                                          robot: str, tmp_path: Path) -> None:
    keys = Keys(robot)
    domain = next_domain()
    processes.start("runtime", "jde_runtime.transport.runtime_service", "--external-router")
    scenario = tmp_path / "bin.yaml"  # one mover: a bin of radius 0.3 m at (4, 1.5)
    scenario.write_text("scenarios:\n  - name: bin\n    map: small\n    start: [2, 1.5, 0.3]\n"
                        "    goal: [8.5, 6.5]\n    timeout_s: 60\n    obstacles:\n"
                        "      - {name: bin, circle: 0.3, path: [[4.0, 1.5]], speed: 0.0}\n")
    processes.start("sim", "simulator.sim_service", "--scenario", str(scenario))
    processes.start("expose", "ros2_bridge.expose", env=ros_env(domain))
    scans: dict[bytes, LaserScan] = {}
    poses: list[Pose] = []
    requests: list[ActivationRequest] = []
    subscribers = [
        client.declare_subscriber(keys.laser, lambda s: scans.setdefault(
            bytes(LaserScan.decode(s.payload.to_bytes()).ranges), None)),
        client.declare_subscriber(keys.pose, lambda s: poses.append(
            Pose.decode(s.payload.to_bytes()))),
        client.declare_subscriber(keys.runtime_request, lambda s: requests.append(
            ActivationRequest.decode(s.payload.to_bytes())))]
    try:
        with ros_node(domain) as node:
            heard = Heard(node, TOPICS)
            wait_until(lambda: all(heard.last(t) for t in ("/scan", "/odom", "/map",
                                                           "/diagnostics", "/markers")),
                       START_S, what="/scan, /odom, /map and /diagnostics from expose")
            # /scan: the stack's own ranges (no echo as +inf), in base_link, on the ROS clock.
            arrived, scan = heard.last("/scan")
            ranges = np.array(scan.ranges, np.float32)
            assert np.isinf(ranges).any() and np.isfinite(ranges).any()
            stack = np.where(np.isinf(ranges), np.float32(scan.range_max), ranges)
            assert stack.tobytes() in scans
            assert scan.header.frame_id == "base_link" and abs(stamp_of(scan) - arrived) < 1.0
            # /odom: the stack's pose, odom → base_link, on the ROS clock.
            arrived, odom = heard.last("/odom")
            assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")
            q = odom.pose.pose.orientation
            seen = (odom.pose.pose.position.x, odom.pose.pose.position.y,
                    conv.yaw_of(q.x, q.y, q.z, q.w))
            assert seen == pytest.approx((poses[-1].x, poses[-1].y, poses[-1].theta), abs=1e-5)
            assert seen == pytest.approx((2.0, 1.5, 0.3), abs=0.05)
            assert abs(stamp_of(odom) - arrived) < 1.0
            # /map: the served map, in map, −1/0/100.
            _at, grid = heard.last("/map")
            served = OccupancyGrid.decode(next(
                r.ok.payload.to_bytes() for r in client.get(keys.map, timeout=5.0) if r.ok))
            small = load_map("small")
            assert grid.header.frame_id == "map"
            assert (grid.info.width, grid.info.height) == (small.width, small.height)
            assert grid.info.resolution == pytest.approx(small.resolution)
            assert list(grid.data) == conv.stack_to_grid_data(served).tolist()
            # /diagnostics: the runtime's view (no schema runs here): the motors, held by nobody.
            _at, array = heard.last("/diagnostics")
            names = {status.name: status for status in array.status}
            assert "jde/motors" in names and names["jde/motors"].level == b"\x00"
            assert "jde/runtime" not in names  # the runtime answers
            # /markers: what was drawn is cleared first; the simulator's mover, in map.
            def cylinders() -> list[Marker]:
                return [m for m in heard.last("/markers")[1].markers
                        if m.type == Marker.CYLINDER]

            bins = wait_until(cylinders, 10.0, what="the mover's marker")
            assert heard.last("/markers")[1].markers[0].action == Marker.DELETEALL
            assert len(bins) == 1 and bins[0].header.frame_id == "map"
            assert (bins[0].pose.position.x, bins[0].scale.x) == pytest.approx((4.0, 0.6))
            # Goals: bad ones refused with a warning, a good one woken Navigation.
            goals = node.create_publisher(PoseStamped, "/goal_pose", reliable())
            cancels = node.create_publisher(Empty, "/goal_cancel", reliable())
            wait_until(lambda: goals.get_subscription_count() and
                       cancels.get_subscription_count(), 20.0, what="expose's goal topics")
            for frame, x, y in (("base_link", 8.5, 6.5), ("map", math.nan, 6.5),
                                ("map", 30.0, 6.5), ("map", 8.5, 6.5)):
                goal = PoseStamped()
                goal.header.frame_id = frame
                goal.pose.position.x, goal.pose.position.y = x, y
                goals.publish(goal)
                time.sleep(0.1)  # the refusals are rate-limited per topic: one line each 5 s
            wait_until(lambda: requests, 10.0, what="the goal's wake request")
            cancels.publish(Empty())
            wait_until(lambda: len(requests) >= 2, 10.0, what="the cancel's sleep request")
    finally:
        for subscriber in subscribers:
            subscriber.undeclare()
    wake, sleep = requests
    assert (wake.target, wake.action, wake.params["goal_x"], wake.params["goal_y"]) == (
        "navigation", "wake", 8.5, 6.5)
    assert (sleep.target, sleep.action) == ("navigation", "sleep")
    log = processes.log("expose")
    assert "dropped bad goal on /goal_pose (1 so far): goal in frame 'base_link'" in log
    assert "navigating to (8.50, 6.50)" in log


@pytest.mark.slow
def test_a_goal_from_rclpy_drives_the_stack_to_arrival(tmp_path: Path, robot: str) -> None:
    domain = next_domain()
    router = f"tcp/127.0.0.1:{free_port()}"
    up = _start_up(tmp_path, domain, router, robot)
    keys = Keys(robot)
    statuses: list[NavigationStatus] = []
    try:
        session = open_session(ZenohSettings(router=router, robot=robot), wait_s=60.0)
        try:
            _status = session.declare_subscriber(  # noqa: F841 - lives with the session
                keys.schema_status("navigation"),
                lambda s: statuses.append(NavigationStatus.decode(s.payload.to_bytes())))
            with ros_node(domain) as node:
                heard = Heard(node, TOPICS)
                goals = node.create_publisher(PoseStamped, "/goal_pose", reliable())
                wait_until(lambda: goals.get_subscription_count() and heard.last("/diagnostics")
                           and len(heard.last("/diagnostics")[1].status) >= 8, START_S,
                           what="expose up and every schema in /diagnostics")
                goal = PoseStamped()
                goal.header.frame_id = "map"
                goal.pose.position.x, goal.pose.position.y = 8.5, 6.5
                goals.publish(goal)
                wait_until(lambda: any(s.phase in ("arrived", "failed") for s in statuses),
                           120.0, interval=0.2, what="the end of the run")
                assert statuses[-1].phase == "arrived", statuses[-1]
                _at, plan = heard.last("/plan")
                last = plan.poses[-1].pose.position
                assert plan.header.frame_id == "map" and len(plan.poses) >= 2
                assert math.hypot(last.x - 8.5, last.y - 6.5) < 0.3
                names = {s.name for s in heard.last("/diagnostics")[1].status}
                assert {"jde/navigation", "jde/vff", "jde/navigation/status"} <= names
        finally:
            session.close()
    finally:
        _stop_up(up)


@pytest.mark.slow
def test_up_with_ros2_no_goals_shows_the_stack_and_takes_no_goal(tmp_path: Path,
                                                                 robot: str) -> None:
    """``jde up --secrets DIR --ros2 expose --ros2-no-goals``: the expose child (given the
    observer's credentials: test_ros2_stack.py checks its spec) still publishes the stack behind
    the ACL (/scan, and /diagnostics from the tree on its role's lane); a /goal_pose from rclpy
    wakes nobody, while the same goal from the operator (the positive control) starts the run."""
    secrets = tmp_path / "secrets"
    create(secrets)
    domain = next_domain()
    router = f"tcp/127.0.0.1:{free_port()}"
    up = _start_up(tmp_path, domain, router, robot, "--secrets", str(secrets), "--ros2-no-goals")
    keys = Keys(robot)
    phases: list[str] = []

    def on_status(sample: zenoh.Sample) -> None:
        phases.append(NavigationStatus.decode(sample.payload.to_bytes()).phase)

    try:
        observer = open_session(as_role(ZenohSettings(router=router, robot=robot),
                                        str(secrets), acl.OBSERVER), wait_s=60.0)
        operator = open_session(as_role(ZenohSettings(router=router, robot=robot),
                                        str(secrets), acl.OPERATOR_ROLE), wait_s=60.0)
        try:
            _status = observer.declare_subscriber(  # noqa: F841 - lives with the session
                keys.schema_status("navigation"), on_status)
            with ros_node(domain) as node:
                heard = Heard(node, {topic: TOPICS[topic] for topic in ("/scan", "/diagnostics")})
                goals = node.create_publisher(PoseStamped, "/goal_pose", reliable())
                wait_until(lambda: heard.last("/scan") and heard.last("/diagnostics")
                           and len(heard.last("/diagnostics")[1].status) >= 8, START_S,
                           what="the read-only expose's /scan and every schema in /diagnostics")
                assert goals.get_subscription_count() == 0  # nobody takes goals from ROS
                goal = PoseStamped()
                goal.header.frame_id = "map"
                goal.pose.position.x, goal.pose.position.y = GOAL
                seen = len(heard.items["/diagnostics"])
                for _ in range(3):
                    goals.publish(goal)
                    time.sleep(0.2)
                # Long enough for a taken goal to show: three more /diagnostics rounds.
                wait_until(lambda: len(heard.items["/diagnostics"]) >= seen + 3, 30.0,
                           what="three more /diagnostics")
                assert all(phase == "idle" for phase in phases), phases
                put_goal(operator, keys, new_goal(*GOAL))
                wait_until(lambda: any(phase != "idle" for phase in phases), 30.0,
                           interval=0.2, what="the operator's goal taken")
        finally:
            observer.close()
            operator.close()
    finally:
        _stop_up(up)
    log = (tmp_path / "up.log").read_text(errors="replace")
    assert "read only" in log and not re.search(r"goal \S+ from /", log)  # it sent none


def _start_up(directory: Path, domain: int, router: str, robot: str,
              *extra: str) -> subprocess.Popen:
    """``jde up --ros2 expose`` with jde-sim on the small map, its output in directory/up.log."""
    env = {**os.environ, **ros_env(domain), "PYTHONPATH": str(REPO)}
    with open(directory / "up.log", "wb") as out:
        return subprocess.Popen([sys.executable, "-m", "bringup.jde", "up", "--ros2", "expose",
                                 "--map", "small", "--router", router, "--robot", robot,
                                 "--health-period", "0", *extra], cwd=directory, env=env,
                                stdout=out, stderr=subprocess.STDOUT, start_new_session=True)


def _stop_up(up: subprocess.Popen) -> None:
    stop_processes([up], 30.0, signal.SIGINT)


def test_the_tf_messages_when_tf2_msgs_is_there():
    """/tf and /tf_static (tf2_msgs is no wheel: its TFMessage is stood in for here; the
    transforms are the real geometry_msgs ones)."""
    from types import SimpleNamespace

    import geometry_msgs.msg

    from ros2_bridge import outbound
    ros = SimpleNamespace(geometry_msgs=geometry_msgs.msg, tf2_msgs=SimpleNamespace(
        TFMessage=lambda transforms: SimpleNamespace(transforms=transforms)))
    frames = outbound.Frames()
    moved = outbound.transform(ros, frames, 12.5, Pose(stamp=1.0, x=3.0, y=4.0, theta=1.0))
    (odom_base,) = moved.transforms
    assert (odom_base.header.frame_id, odom_base.child_frame_id) == ("odom", "base_link")
    assert (odom_base.header.stamp.sec, odom_base.header.stamp.nanosec) == (12, 500_000_000)
    r = odom_base.transform.rotation
    assert (odom_base.transform.translation.x, odom_base.transform.translation.y) == (3.0, 4.0)
    assert conv.yaw_of(r.x, r.y, r.z, r.w) == pytest.approx(1.0)
    (map_odom,) = outbound.map_to_odom(ros, frames, 12.5).transforms
    assert (map_odom.header.frame_id, map_odom.child_frame_id) == ("map", "odom")
    assert map_odom.transform.rotation.w == 1.0 and map_odom.transform.translation.x == 0.0
