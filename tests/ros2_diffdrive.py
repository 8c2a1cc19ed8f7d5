"""A ROS 2 robot for the tests, as a robot's driver would be: one rclpy node that integrates
/cmd_vel (geometry_msgs/Twist) into a differential drive with acceleration limits, publishes
/odom (nav_msgs/Odometry, odom → base_link, aligned with the map) and ray-casts /scan
(sensor_msgs/LaserScan, +inf for no echo) on a map, with a person walking across it. Every
contact (the body's disc touching a wall or the person) is printed as ``CONTACT``; the pose
once a second as ``POSE x y theta``; each command to start or to stop moving as ``MOVE t`` or
``ZERO t`` (t: time.monotonic(), one clock for every process here). SIGUSR1 silences /scan
(and SIGUSR1 again brings it back), as a laser driver that hangs.

    python -m tests.ros2_diffdrive --map small --pose 1.5 1.5 0 --walker 7.5 1 7.5 7 0.4

With ``--stamped`` it takes TwistStamped and, from their stamps (the scan each command was
computed from), measures the scan → command latency (``--latency-out FILE``); it also sends
each scan on /hop_scan and times the TwistStamped a bare relay answers on /hop_cmd (the
baseline of benchmarks/ros2_bench.py).
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
import time

import numpy as np
import rclpy
import rclpy.executors
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import LaserScan

from maps import load_map
from simulator.laser import Laser, LaserParams

PHYSICS_HZ, ODOM_HZ, SCAN_HZ = 100.0, 50.0, 10.0
WALKER_RADIUS = 0.3  # m


def approach(value: float, target: float, up: float, down: float, dt: float) -> float:
    """``value`` moved towards ``target`` by at most up·dt (speeding up) or down·dt."""
    step = (up if abs(target) > abs(value) and target * value >= 0 else down) * dt
    return target if abs(target - value) <= step else value + math.copysign(step, target - value)


def _key(stamp) -> int:
    return round((stamp.sec + stamp.nanosec * 1e-9) * 1e4)


class DiffDrive:
    def __init__(self, node: Node, args: argparse.Namespace) -> None:
        self.node, self.args = node, args
        self.map = load_map(args.map)
        self.laser = Laser(LaserParams(beams=181, fov_deg=180.0, range_max=8.0),
                           self.map.solid, self.map.resolution, self.map.origin[:2])
        self.x, self.y, self.theta = args.pose
        self.v = self.w = 0.0
        self.target = (0.0, 0.0)
        self.silent = False  # SIGUSR1 toggles: the laser driver stops publishing /scan
        signal.signal(signal.SIGUSR1, self._toggle_laser)
        self.touching = False
        self.contacts = 0
        self.started = time.monotonic()
        self.last = self.started
        self.last_print = 0.0
        # Per path (0: the bridge and the stack on /cmd_vel; 1: a bare relay on /hop_cmd):
        # scan stamp (0.1 ms) → its publication, and (path, stamp s, ms to its command).
        self.published: tuple[dict[int, float], dict[int, float]] = ({}, {})
        self.latencies: list[tuple[int, float, float]] = []
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        if args.stamped:
            # Its own node and thread: a command is timed when it arrives, not when the
            # physics step or the ray casting of this single-threaded driver let it run.
            self.listener = Node("diffdrive_cmd")
            self.listener.create_subscription(TwistStamped, "/cmd_vel",
                                              lambda m: self._on_stamped(m, 0), reliable)
            # The baseline: the same scan through a bare rclpy relay (/hop_scan → /hop_cmd).
            self.hop_pub = node.create_publisher(LaserScan, "/hop_scan", qos_profile_sensor_data)
            self.listener.create_subscription(TwistStamped, "/hop_cmd",
                                              lambda m: self._on_stamped(m, 1), reliable)
            executor = rclpy.executors.SingleThreadedExecutor()
            executor.add_node(self.listener)
            threading.Thread(target=executor.spin, daemon=True).start()
        else:
            node.create_subscription(Twist, "/cmd_vel", self._on_cmd, reliable)
        self.odom_pub = node.create_publisher(Odometry, "/odom", reliable)
        self.scan_pub = node.create_publisher(LaserScan, "/scan", qos_profile_sensor_data)
        node.create_timer(1.0 / PHYSICS_HZ, self._step)
        node.create_timer(1.0 / ODOM_HZ, self._odom)
        node.create_timer(1.0 / SCAN_HZ, self._scan)

    def _on_cmd(self, msg: Twist) -> None:
        moving = msg.linear.x != 0.0 or msg.angular.z != 0.0
        if moving != (self.target != (0.0, 0.0)):  # told to start or to stop: when (monotonic)
            print(f"{'MOVE' if moving else 'ZERO'} {time.monotonic():.4f}", flush=True)
        self.target = (msg.linear.x, msg.angular.z)

    def _on_stamped(self, msg: TwistStamped, path: int) -> None:
        """The bridge stamps a command with its scan's stamp: the latency of that scan."""
        # The stamp went through the stack as float seconds (0.4 µs steps at today's epoch).
        key = _key(msg.header.stamp)
        published = self.published[path]
        sent = next((published.pop(k) for k in (key, key - 1, key + 1) if k in published), None)
        if sent is not None:
            self.latencies.append((path, key / 1e4, (time.perf_counter() - sent) * 1000.0))
        if path == 0:
            self._on_cmd(msg.twist)

    def _toggle_laser(self, _signum: int, _frame: object) -> None:
        self.silent = not self.silent
        print(f"LASER {'OFF' if self.silent else 'ON'} {time.monotonic():.4f}", flush=True)

    def walker(self) -> tuple[float, float]:
        x0, y0, x1, y1, speed = self.args.walker
        length = math.hypot(x1 - x0, y1 - y0)
        s = (speed * (time.monotonic() - self.started)) % (2 * length)
        s = s if s <= length else 2 * length - s  # there and back
        return x0 + (x1 - x0) * s / length, y0 + (y1 - y0) * s / length

    def _step(self) -> None:
        now = time.monotonic()
        dt, self.last = min(now - self.last, 0.05), now
        a = self.args
        self.v = approach(self.v, self.target[0], a.accel, a.brake, dt)
        self.w = approach(self.w, self.target[1], a.angular_accel, a.angular_accel, dt)
        theta = self.theta + self.w * dt
        x = self.x + self.v * math.cos(theta) * dt
        y = self.y + self.v * math.sin(theta) * dt
        wx, wy = self.walker()
        wall = not self.map.disc_free(x, y, a.radius)
        person = math.hypot(x - wx, y - wy) < a.radius + WALKER_RADIUS
        if (wall or person) and not self.touching:
            self.contacts += 1
            print(f"CONTACT {self.contacts} with {'a wall' if wall else 'the person'} at "
                  f"({x:.2f}, {y:.2f})", flush=True)
        self.touching = wall or person
        if wall:  # a wall stops the body
            self.v = 0.0
        else:
            self.x, self.y = x, y
        self.theta = math.atan2(math.sin(theta), math.cos(theta))
        if now - self.last_print >= 1.0:
            self.last_print = now
            print(f"POSE {self.x:.3f} {self.y:.3f} {self.theta:.3f} v {self.v:.2f}", flush=True)

    def _odom(self) -> None:
        msg = Odometry()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
        msg.pose.pose.position.x, msg.pose.pose.position.y = self.x, self.y
        msg.pose.pose.orientation.z = math.sin(self.theta / 2)
        msg.pose.pose.orientation.w = math.cos(self.theta / 2)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = self.v, self.w
        self.odom_pub.publish(msg)

    def _scan(self) -> None:
        if self.silent:
            return
        wx, wy = self.walker()
        ranges = self.laser.scan(self.x, self.y, self.theta,
                                 np.array([[wx, wy, WALKER_RADIUS]]), np.zeros((0, 5)))
        msg = LaserScan()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = "base_scan"
        params = self.laser.params
        msg.angle_min, msg.angle_increment = params.angle_min, params.angle_increment
        msg.angle_max = params.angle_min + params.angle_increment * (params.beams - 1)
        msg.scan_time, msg.range_min, msg.range_max = 1.0 / SCAN_HZ, 0.05, params.range_max
        msg.ranges = np.where(ranges >= params.range_max, np.inf, ranges).tolist()
        stamped = self.args.stamped
        for published in self.published if stamped else ():
            if len(published) > 100:
                published.pop(next(iter(published)))
            published[_key(msg.header.stamp)] = time.perf_counter()
        self.scan_pub.publish(msg)
        if stamped:
            self.hop_pub.publish(msg)


def main() -> None:
    parser = argparse.ArgumentParser(prog="ros2_diffdrive")
    parser.add_argument("--map", default="small")
    parser.add_argument("--pose", type=float, nargs=3, default=[1.5, 1.5, 0.0])
    parser.add_argument("--walker", type=float, nargs=5, default=[7.5, 1.0, 7.5, 7.0, 0.0],
                        metavar=("X0", "Y0", "X1", "Y1", "SPEED"))
    parser.add_argument("--radius", type=float, default=0.25)
    parser.add_argument("--accel", type=float, default=1.5)
    parser.add_argument("--brake", type=float, default=2.5)
    parser.add_argument("--angular-accel", type=float, default=6.0)
    parser.add_argument("--stamped", action="store_true", help="take TwistStamped commands")
    parser.add_argument("--latency-out", metavar="FILE",
                        help="with --stamped: write, a line each, the path (0 /cmd_vel, 1 the "
                             "bare relay /hop_scan → /hop_cmd), the scan's stamp (s) and its "
                             "scan → command latency (ms)")
    args = parser.parse_args()
    # The command listener's thread must not wait up to 5 ms for the GIL held by the
    # physics: a C++ driver would not make it wait, and the hops it is compared with do not.
    sys.setswitchinterval(2e-4)
    rclpy.init()
    node = Node("diffdrive")
    drive = DiffDrive(node, args)
    print("diffdrive up", flush=True)
    try:
        executor = rclpy.executors.SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        if args.latency_out:
            np.savetxt(args.latency_out, np.array(drive.latencies).reshape(-1, 3), "%.4f")
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
