"""``jde ros2 expose``: the stack seen from ROS 2 (rviz2 and any ROS 2 tool), whatever drives
the robot (``jde-sim`` or ``jde ros2 robot``).

One rclpy node (``jde_expose``) and one Zenoh session. Zenoh callbacks only queue the raw
samples; the executor's thread decodes and publishes them (a timer drains the queue), and a
thread of its own asks the stack's queries (map, schema tree) now and then. Published:
``/scan``, ``/odom`` (and ``/tf`` odom → base_link when ``tf2_msgs`` is importable), ``/map``
(transient local), ``/plan`` (the reference route), ``/diagnostics`` (the schema tree and the
navigation status) and ``/markers`` (VFF's security rectangle, the movers, the goal).
The data topics are relative to the node's namespace (``--ros-args -r __ns:=/jde`` gives
``/jde/scan`` ...): beside a ROS 2 robot, whose driver has ``/scan`` and ``/odom`` and its own
TF, ``jde up --ros2 robot --ros2 expose`` puts them under ``/jde`` without TF; diagnostics,
goals and TF keep their global names.
Taken: ``/goal_pose`` (``geometry_msgs/PoseStamped``, rviz2's 2D Goal Pose) as a goal and
``/goal_cancel`` (``std_msgs/Empty``) as a cancel; a bad goal is refused with a warning.
Stamps: the stack's, shifted onto the ROS clock when the two differ (a simulator's time).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import queue
import sys
import threading
import time
from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import zenoh

from jde_runtime.plumbing.process import setup_logging, stop_on_signals
from jde_runtime.transport.zenoh_session import add_zenoh_arguments, settings_from_args
from jde_runtime.wire.codec import DropCounter, MalformedMessage
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import Clock, TreeReply
from operator_tools import client
from operator_tools.command_line import OneLineParser
from operator_tools.goal_follower import new_goal, put_goal
from robot_interface.messages import LaserScan, OccupancyGrid, Pose
from ros2_bridge import conversions as conv
from ros2_bridge import outbound
from ros2_bridge import ros as rosmod
from ros2_bridge.lifetime import run_node
from ros2_bridge.robot_args import split_ros_args
from schemas.navigation_messages import GradientField, NavigationPhase, NavigationStatus
from schemas.rectangle import security_sizes
from simulator.sim_messages import MoverStates

log = logging.getLogger("jde.ros2")
NODE = "jde_expose"
PARAMETERS: dict[str, Any] = {
    "map_frame": "map", "odom_frame": "odom", "base_frame": "base_link",
    "goal_topic": "/goal_pose", "cancel_topic": "/goal_cancel",
    "diagnostics_period_s": 1.0,  # s between /diagnostics and markers
    "publish_tf": True,  # /tf odom → base_link and /tf_static map → odom (the stack's pose is
    #                      the pose on the map); off beside a robot that publishes its own
}
SAME_CLOCK_S = 1.0  # s: a stack clock this close to the ROS clock is the ROS clock itself
MAP_PERIOD_S = 2.0  # s between two looks at the served map (its version)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="jde ros2 expose",
        description="Show the stack to ROS 2 tools: /scan, /odom, /map, /plan, /diagnostics, "
                    "/markers (and /tf when tf2_msgs is installed); take goals from "
                    "/goal_pose (rviz2's 2D Goal Pose) and cancels from /goal_cancel. Under "
                    "jde up --secrets it runs with the operator role (the observer role with "
                    "--no-goals, jde up's --ros2-no-goals). Arguments after "
                    "--ros-args go to ROS (e.g. -p map_frame:=world).",
        epilog="example: jde ros2 expose --robot robot; then rviz2, fixed frame 'map'")
    parser.add_argument("--no-goals", action="store_true",
                        help="read only: take no goal or cancel from ROS (then the observer "
                             "role's credentials are enough)")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    add_zenoh_arguments(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    ours, ros_args = split_ros_args(list(sys.argv[1:] if argv is None else argv))
    args = build_parser().parse_args(ours)
    try:
        ros = rosmod.load("diagnostic_msgs", "visualization_msgs", "std_msgs")
        settings = settings_from_args(args)
        keys = Keys(settings.robot, settings.user)  # (its role: its lane of the tree)
    except (rosmod.MissingROS, ValueError) as error:
        print(f"jde ros2 expose: error: {error}", file=sys.stderr)
        return 2
    setup_logging("jde.ros2", args.verbose)
    return run_node(ros, "jde ros2 expose", NODE, ros_args, settings, stop_on_signals(),
                    lambda node, session: Expose(ros, node, session, keys,
                                                 goals=not args.no_goals))


class Expose:
    def __init__(self, ros: SimpleNamespace, node: Any, session: zenoh.Session,
                 keys: Keys, goals: bool = True) -> None:
        self.ros, self.node, self.session, self.keys = ros, node, session, keys
        self.goals = goals
        self.p = {key: node.declare_parameter(key, default).value
                  for key, default in PARAMETERS.items()}
        self.frames = outbound.Frames(self.p["map_frame"], self.p["odom_frame"],
                                      self.p["base_frame"])
        self.inbox: queue.SimpleQueue[tuple[str, bytes]] = queue.SimpleQueue()
        self.drops = DropCounter(log, what="bad message")
        self.refused = DropCounter(log, what="bad goal")
        self.offset = 0.0  # s: ROS time − stack time
        self.grid: OccupancyGrid | None = None
        self.tree: TreeReply | None = None
        self.status: NavigationStatus | None = None
        self.movers: MoverStates | None = None
        self._lock = threading.Lock()  # grid and tree: set by the poller, read by the executor
        self._decoders = {keys.laser: (LaserScan, self._on_scan), keys.pose: (Pose, self._on_pose),
                          keys.clock: (Clock, self._on_clock),
                          keys.movers: (MoverStates, self._on_movers),
                          keys.schema_status("navigation"): (NavigationStatus, self._on_status),
                          keys.stimulus("gradient"): (GradientField, self._on_gradient)}

    # --- wiring ---------------------------------------------------------------------------
    def run(self, stop: threading.Event) -> None:
        ros, node = self.ros, self.node
        sensors, reliable = rosmod.sensor_qos(ros), rosmod.reliable_qos(ros)
        latched = rosmod.latched_qos(ros)
        self.pub = {
            "scan": node.create_publisher(ros.sensor_msgs.LaserScan, "scan", sensors),
            "odom": node.create_publisher(ros.nav_msgs.Odometry, "odom", reliable),
            "map": node.create_publisher(ros.nav_msgs.OccupancyGrid, "map", latched),
            "plan": node.create_publisher(ros.nav_msgs.Path, "plan", latched),
            "diagnostics": node.create_publisher(ros.diagnostic_msgs.DiagnosticArray,
                                                 "/diagnostics", reliable),
            "markers": node.create_publisher(ros.visualization_msgs.MarkerArray, "markers",
                                             reliable)}
        if ros.tf2_msgs is not None and self.p["publish_tf"]:
            self.pub["tf"] = node.create_publisher(ros.tf2_msgs.TFMessage, "/tf", reliable)
            static = node.create_publisher(ros.tf2_msgs.TFMessage, "/tf_static", latched)
            static.publish(outbound.map_to_odom(ros, self.frames, self._ros_now()))
            self.static_tf = static  # kept: a late rviz2 gets it from this publisher
        elif self.p["publish_tf"]:
            log.info("tf2_msgs is not importable: no /tf (in rviz2 use fixed frame %r; /odom "
                     "and the markers carry the pose)", self.frames.map)
        if self.goals:
            node.create_subscription(ros.geometry_msgs.PoseStamped, self.p["goal_topic"],
                                     self._on_goal, reliable)
            node.create_subscription(ros.std_msgs.Empty, self.p["cancel_topic"],
                                     self._on_cancel, reliable)
        steady = ros.clock.Clock(clock_type=ros.clock.ClockType.STEADY_TIME)
        node.create_timer(0.01, self._drain, clock=steady)
        node.create_timer(float(self.p["diagnostics_period_s"]), self._periodic, clock=steady)
        subscribers = [self.session.declare_subscriber(key, self._queue(key))
                       for key in self._decoders]
        poller = threading.Thread(target=self._poll, args=(stop,), name="expose-poll",
                                  daemon=True)
        poller.start()
        log.info("exposing robot %r to ROS 2 (%s)", self.keys.robot,
                 f"goals on {self.p['goal_topic']}" if self.goals else "read only")
        executor = ros.executors.SingleThreadedExecutor()
        executor.add_node(node)
        try:
            while not stop.is_set():
                executor.spin_once(timeout_sec=0.05)
        finally:
            poller.join(timeout=5.0)
            for subscriber in subscribers:
                subscriber.undeclare()

    def _queue(self, key: str) -> Callable[[zenoh.Sample], None]:
        def receive(sample: zenoh.Sample) -> None:
            self.inbox.put((key, sample.payload.to_bytes()))
        return receive

    def _poll(self, stop: threading.Event) -> None:
        """The queries, off the executor: the tree every period, the map when it changes."""
        next_map = 0.0
        while not stop.wait(float(self.p["diagnostics_period_s"]) / 2):
            with contextlib.suppress(zenoh.ZError):
                tree = client.query_one(self.session, self.keys.tree, TreeReply,
                                        timeout=1.0)
                with self._lock:
                    self.tree = tree
                if time.monotonic() >= next_map:
                    next_map = time.monotonic() + MAP_PERIOD_S
                    grid = client.grid(self.session, self.keys, timeout=2.0)
                    if grid is not None and (self.grid is None or (grid.name, grid.version) != (
                            self.grid.name, self.grid.version)):
                        with self._lock:
                            self.grid = grid
                        self.inbox.put(("map", b""))

    # --- stack → ROS ----------------------------------------------------------------------
    def _drain(self) -> None:
        while True:
            try:
                key, raw = self.inbox.get_nowait()
            except queue.Empty:
                return
            if key == "map":
                with self._lock:
                    grid = self.grid
                self.pub["map"].publish(outbound.grid(self.ros, self.frames, self._ros_now(),
                                                      grid))
                log.info("map %s (%d×%d) on %s", grid.name, grid.width, grid.height,
                         self.pub["map"].topic_name)
                continue
            message_type, handler = self._decoders[key]
            try:
                handler(message_type.decode(raw))
            except MalformedMessage as error:
                self.drops.drop(key, str(error))

    def _ros_now(self) -> float:
        return rosmod.seconds(self.node.get_clock().now())

    def _stamp(self, stack_stamp: float) -> float:
        return stack_stamp + self.offset

    def _on_clock(self, clock: Clock) -> None:
        offset = self._ros_now() - clock.stamp
        self.offset = 0.0 if abs(offset) < SAME_CLOCK_S else offset

    def _on_scan(self, scan: LaserScan) -> None:
        self.pub["scan"].publish(outbound.scan(self.ros, self.frames, self._stamp(scan.stamp),
                                               scan))

    def _on_pose(self, pose: Pose) -> None:
        stamp = self._stamp(pose.stamp)
        self.pub["odom"].publish(outbound.odometry(self.ros, self.frames, stamp, pose))
        if "tf" in self.pub:
            self.pub["tf"].publish(outbound.transform(self.ros, self.frames, stamp, pose))

    def _on_movers(self, movers: MoverStates) -> None:
        self.movers = movers

    def _on_status(self, status: NavigationStatus) -> None:
        self.status = status

    def _on_gradient(self, gradient: GradientField) -> None:
        if gradient.route:
            self.pub["plan"].publish(outbound.path(self.ros, self.frames, self._ros_now(),
                                                   gradient))

    def _periodic(self) -> None:
        with self._lock:
            tree = self.tree
        now = self._ros_now()
        self.pub["diagnostics"].publish(outbound.diagnostics(self.ros, now, self.keys.robot,
                                                             tree, self.status))
        status = self.status
        goal = ((status.goal_x, status.goal_y) if status is not None
                and status.phase != NavigationPhase.IDLE
                and not NavigationPhase(status.phase).done else None)
        self.pub["markers"].publish(outbound.markers(
            self.ros, self.frames, now, rectangle=self._rectangle(tree), movers=self.movers,
            goal=goal))

    @staticmethod
    def _rectangle(tree: TreeReply | None) -> dict[str, float] | None:
        vff = next((s for s in tree.schemas if s.name == "vff"), None) if tree else None
        if vff is None:
            return None
        try:
            sizes = security_sizes(vff.params)
        except (KeyError, TypeError, ValueError):
            return None
        return {"front": sizes["security_front"], "back": sizes["security_back"],
                "half_width": sizes["security_half_width"],
                "invaded": vff.state in ("READY", "ACTIVE")}

    # --- ROS → stack ----------------------------------------------------------------------
    def _on_goal(self, msg: Any) -> None:
        position = msg.pose.position
        try:
            x, y = conv.goal_from_pose(msg.header.frame_id, position.x, position.y,
                                       (self.frames.map, self.frames.odom))
            with self._lock:
                grid = self.grid
            client.check_goal(x, y, grid)
        except ValueError as error:  # BadInput included
            self.refused.drop(self.p["goal_topic"], str(error))
            return
        goal = new_goal(x, y)
        put_goal(self.session, self.keys, goal)
        log.info("goal %s from %s: navigating to (%.2f, %.2f)", goal.name,
                 self.p["goal_topic"], x, y)

    def _on_cancel(self, _msg: Any) -> None:
        client.cancel(self.session, self.keys)
        log.info("cancel from %s: navigation put to sleep", self.p["cancel_topic"])


if __name__ == "__main__":
    sys.exit(main())
