"""ROS 2 test rig: a DDS domain of its own per test, rclpy nodes in the test process, the
environment for the bridge processes (localhost-only discovery, the same domain), and
``jde ros2 robot`` started between a fake ROS robot and the test playing the runtime.

Import it only after ``pytest.importorskip("rclpy")``: it imports rclpy at the top.
"""

from __future__ import annotations

import itertools
import math
import os
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import TypeVar

import rclpy
import zenoh
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import LaserScan

from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import Clock, MotorCommand
from robot_interface.messages import LaserScan as StackScan
from robot_interface.messages import OccupancyGrid as StackGrid
from robot_interface.messages import Pose
from tests.conftest import Processes, wait_until

M = TypeVar("M")  # a ROS message
LEASE_S, INPUTS_S = 0.3, 0.5  # the bridge's --lease and --input-timeout in these tests
TICK_S = LEASE_S / 4  # how often the bridge checks them
START_S = 60.0  # first start: rclpy, Fast DDS discovery, Zenoh
_domains = itertools.count((os.getpid() % 40) * 2)


def next_domain() -> int:
    """A DDS domain id for one test (1-100; the localhost range keeps tests off the LAN)."""
    return 1 + next(_domains) % 100


def ros_env(domain: int) -> dict[str, str]:
    """What a child process needs to be in the test's DDS domain, on this host only."""
    return {"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
            "ROS_LOCALHOST_ONLY": "1"}


@contextmanager
def ros_node(domain: int, name: str = "test_robot") -> Iterator[Node]:
    """An rclpy node in its own context on ``domain``, spun on a thread; shut down after."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = Node(name, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set() and context.ok():
            executor.spin_once(timeout_sec=0.02)

    spinner = threading.Thread(target=spin, name=f"spin-{name}", daemon=True)
    spinner.start()
    try:
        yield node
    finally:
        stop.set()
        spinner.join(timeout=2.0)
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)


def reliable(depth: int = 10) -> QoSProfile:
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def latched() -> QoSProfile:
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


@dataclass
class Received:
    """Twists heard on /cmd_vel, with their arrival (monotonic s)."""

    lock: threading.Lock = field(default_factory=threading.Lock)
    items: list[tuple[float, float, float]] = field(default_factory=list)  # (at, v, w)

    def add(self, msg: Twist) -> None:
        with self.lock:
            self.items.append((time.monotonic(), msg.linear.x, msg.angular.z))

    def since(self, at: float) -> list[tuple[float, float, float]]:
        with self.lock:
            return [item for item in self.items if item[0] >= at]

    def first_stop_after(self, at: float) -> float | None:
        """The arrival of the first zero Twist at or after ``at``."""
        return next((t for t, v, w in self.since(at) if v == 0.0 and w == 0.0), None)


class FakeRobot:
    """A minimal ROS 2 robot driver: /scan and /odom at fixed rates (what it publishes is set
    by the test), and every /cmd_vel Twist recorded."""

    def __init__(self, node: Node, ranges: Callable[[], list[float]] | None = None,
                 scan_hz: float = 10.0, odom_hz: float = 20.0, stamped: bool = False) -> None:
        self.node = node
        self.pose = (1.5, 1.5, 0.0)
        self.ranges = ranges or (lambda: [2.0] * 181)
        self.scanning = True
        self.odometry = True
        self.scan_fault: Callable[[LaserScan], None] | None = None  # spoils each scan
        self.odom_fault: Callable[[Odometry], None] | None = None
        self.cmd = Received()
        self.scan_pub = node.create_publisher(LaserScan, "/scan", qos_profile_sensor_data)
        self.odom_pub = node.create_publisher(Odometry, "/odom", reliable())
        self.map_pub = node.create_publisher(OccupancyGrid, "/map", latched())
        self.stamped: list[TwistStamped] = []  # with stamped: every TwistStamped as it came
        if stamped:
            node.create_subscription(TwistStamped, "/cmd_vel", self._on_stamped, reliable())
        else:
            node.create_subscription(Twist, "/cmd_vel", self.cmd.add, reliable())
        node.create_timer(1.0 / scan_hz, self._scan)
        node.create_timer(1.0 / odom_hz, self._odom)

    def _on_stamped(self, msg: TwistStamped) -> None:
        self.stamped.append(msg)
        self.cmd.add(msg.twist)

    def scan_message(self) -> LaserScan:
        msg = LaserScan()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = "base_scan"
        ranges = self.ranges()
        msg.angle_min, msg.angle_increment = -1.5707963, 3.1415926 / (len(ranges) - 1)
        msg.angle_max = msg.angle_min + msg.angle_increment * (len(ranges) - 1)
        msg.range_min, msg.range_max = 0.1, 8.0
        msg.ranges = [float(r) for r in ranges]
        return msg

    def _scan(self) -> None:
        if self.scanning:
            publish_spoiled(self.scan_pub, self.scan_message(), self.scan_fault)

    def odom_message(self) -> Odometry:
        msg = Odometry()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
        x, y, theta = self.pose
        msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
        msg.pose.pose.orientation.z = math.sin(theta / 2)
        msg.pose.pose.orientation.w = math.cos(theta / 2)
        return msg

    def _odom(self) -> None:
        if self.odometry:
            publish_spoiled(self.odom_pub, self.odom_message(), self.odom_fault)


def publish_spoiled(publisher: Publisher, msg: M, fault: Callable[[M], None] | None) -> None:
    """Publish ``msg`` after the test's ``fault`` (if any) spoiled it."""
    if fault is not None:
        fault(msg)
    publisher.publish(msg)


class Latest:
    """The last message of each stack key the test listens to."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self.values: dict[str, object] = {}
        self.subscribers = [session.declare_subscriber(key, self._on(key, kind))
                            for key, kind in ((keys.laser, StackScan), (keys.pose, Pose),
                                              (keys.clock, Clock))]

    def _on(self, key: str, kind: type):
        def receive(sample: zenoh.Sample) -> None:
            self.values[key] = kind.decode(sample.payload.to_bytes())
        return receive

    def close(self) -> None:
        for subscriber in self.subscribers:
            subscriber.undeclare()


class Runtime:
    """The test plays the runtime: its liveliness token and a steady gated command."""

    def __init__(self, session: zenoh.Session, keys: Keys, token: bool = True) -> None:
        self.session, self.keys = session, keys
        self.token = session.liveliness().declare_token(keys.runtime_alive) if token else None
        self.command = (0.4, 0.2)
        # The stamp of the data a command carries (None: 0, unstamped); every one sent.
        self.stamp: Callable[[], float] | None = None
        self.stamps: list[float] = []
        self.sending = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._send, daemon=True)
        self._thread.start()

    def _send(self) -> None:
        publisher = self.session.declare_publisher(self.keys.motors)
        try:
            while not self._stop.wait(0.1):
                if self.sending.is_set():
                    v, w = self.command
                    stamp = self.stamp() if self.stamp is not None else 0.0
                    self.stamps.append(stamp)
                    publisher.put(MotorCommand(v=v, w=w, source="vff", stamp=stamp).encode())
        finally:
            publisher.undeclare()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        if self.token is not None:
            self.token.undeclare()


def served_map(client: zenoh.Session, keys: Keys) -> StackGrid | None:
    """The map the stack serves (the bridge's, from the ROS /map), or None while none is."""
    for reply in client.get(keys.map, timeout=2.0):
        if reply.ok is not None:
            return StackGrid.decode(reply.ok.payload.to_bytes())
    return None


def start_bridge(processes: Processes, domain: int, *args: str) -> subprocess.Popen[bytes]:
    """``jde ros2 robot`` in the test's DDS domain, with the tests' lease and input timeout."""
    return processes.start("ros2", "ros2_bridge.robot", "--lease", str(LEASE_S),
                           "--input-timeout", str(INPUTS_S), *args, env=ros_env(domain))


def driving(fake: FakeRobot, since: float) -> bool:
    """Whether the robot got a Twist that moves it at or after ``since``."""
    return any(v != 0.0 for _t, v, _w in fake.cmd.since(since))


Bridged = tuple[FakeRobot, Runtime, subprocess.Popen[bytes]]  # robot, commands, bridge


@contextmanager
def robot_on_bridge(processes: Processes, domain: int, client: zenoh.Session, keys: Keys, *,
                    token: bool = True) -> Iterator[Bridged]:
    """The bridge started, the stack's motor commands (``token``: they hold the runtime's
    token, else a real runtime does) and the fake ROS robot, once the bridge publishes its
    laser to the stack; the commands closed after."""
    bridge = start_bridge(processes, domain)
    commands = Runtime(client, keys, token=token)
    heard = Latest(client, keys)
    try:
        with ros_node(domain) as node:
            fake = FakeRobot(node)
            wait_until(lambda: keys.laser in heard.values, START_S, what="the bridge")
            yield fake, commands, bridge
    finally:
        heard.close()
        commands.close()
