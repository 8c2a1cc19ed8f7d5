"""``jde ros2 robot``: a ROS 2 robot as the stack's robot, in place of ``jde-sim``.

One rclpy node (``jde_robot``) and one Zenoh session in one process. It plays the simulator's
part on Zenoh with the same keys and messages, so no schema knows the difference: the laser,
the pose and the clock (the ROS clock, ``use_sim_time`` included), the map queryable (the
``/map`` topic, or ``--map FILE``), the ``sim_describe`` answer and the ``sim_alive`` token;
it turns the runtime's gated motor command into ``/cmd_vel``. Topic names, the command lease,
the input timeout and the laser's mounting are ROS parameters declared on the node (the
command-line flags set them; ``--ros-args -p name:=value`` works too). Safety
(:class:`ros2_bridge.safety.MotorGuard`): a zero Twist when the lease runs out, when the
runtime goes, when the laser or the pose go silent, and when the bridge stops.
"""

from __future__ import annotations

import contextlib
import logging
import math
import re
import sys
import threading
import time
from collections import deque
from types import SimpleNamespace
from typing import Any

import zenoh

from jde_runtime.config.params import ParameterError, apply_overrides, node_params
from jde_runtime.config.robot_body import RobotSpec
from jde_runtime.plumbing.process import set_realtime, setup_logging, stop_on_signals
from jde_runtime.security.identity import ProcessIdentity, ServiceDescription
from jde_runtime.security.sensor_signing import sensor_signer
from jde_runtime.transport.dispatch import decode_sample
from jde_runtime.transport.zenoh_session import settings_from_args
from jde_runtime.wire.codec import DropCounter
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import Clock, MotorCommand
from maps import MapError, load_map
from robot_interface.messages import OccupancyGrid, Pose
from ros2_bridge import conversions as conv
from ros2_bridge import ros as rosmod
from ros2_bridge.lifetime import run_node
from ros2_bridge.mounting import StaticFrames, add_message
from ros2_bridge.robot_args import PARAMETERS, build_parser, overrides, split_ros_args
from ros2_bridge.safety import MotorGuard
from simulator.latency import LatencyTracker
from simulator.sim_messages import SimReply, SimStats

log = logging.getLogger("jde.ros2")
NODE = "jde_robot"
NUMBERS = re.compile(r"-?\d[\d.e+-]*")
SWITCH_INTERVAL_S = 2e-4  # s: see RobotBridge.run
ODOM_HISTORY = 200  # odometry poses kept to pair a localiser's stamp with (≈ 4 s at 50 Hz)


def main(argv: list[str] | None = None) -> int:
    ours, ros_args = split_ros_args(list(sys.argv[1:] if argv is None else argv))
    args = build_parser().parse_args(ours)
    try:
        ros = rosmod.load()
    except rosmod.MissingROS as error:
        print(f"jde ros2 robot: error: {error}", file=sys.stderr)
        return 2
    try:
        settings = settings_from_args(args)
        keys = Keys(settings.robot)
        params = apply_overrides(node_params("ros2", args.params), args.param, node="ros2")
        spec = RobotSpec.from_params(params)
        fixed_map = load_map(args.map).to_message(1) if args.map else None
        values = overrides(args)
        for flag, key in (("--lease", "command_lease_s"), ("--input-timeout", "input_timeout_s")):
            if key in values and not values[key] > 0:
                raise ValueError(f"{flag} must be > 0 s, got {values[key]}")
    except (ParameterError, MapError, ValueError) as error:
        print(f"jde ros2 robot: error: {error}", file=sys.stderr)
        return 2
    setup_logging("jde.ros2", args.verbose)
    return run_node(
        ros, "jde ros2 robot", NODE, ros_args, settings, stop_on_signals(),
        lambda node, session: RobotBridge(ros, node, session, keys, spec, fixed_map),
        [ros.parameter.Parameter(key, value=value) for key, value in values.items()])


class RobotBridge:
    """The node's subscriptions, publishers and timers, and the Zenoh side."""

    def __init__(self, ros: SimpleNamespace, node: Any, session: zenoh.Session, keys: Keys,
                 spec: RobotSpec, fixed_map: OccupancyGrid | None) -> None:
        self.ros, self.node, self.session, self.keys, self.spec = ros, node, session, keys, spec
        self.p = {key: node.declare_parameter(key, default).value
                  for key, default in PARAMETERS.items()}
        self.guard = MotorGuard(float(self.p["command_lease_s"]), float(self.p["input_timeout_s"]))
        self.mount = conv.Mount(float(self.p["laser_x"]), float(self.p["laser_y"]),
                                float(self.p["laser_yaw"]))
        # With tf2_msgs, /tf_static's base frame → the scan's frame, else the parameters.
        self.frames = StaticFrames() if ros.tf2_msgs is not None else None
        self.mounts: dict[str, conv.Mount] = {}  # scan frame_id → its mounting, decided once
        self.drops = DropCounter(log, what="bad ROS message")
        self.stale = DropCounter(log, what="motor command")
        self.tracker = LatencyTracker()
        self.grid = fixed_map
        self.fixed_map = fixed_map is not None
        self.pose: Pose | None = None
        self.correction = (0.0, 0.0, 0.0)  # map → odom (a localiser's)
        self.odom_history: deque[tuple[float, tuple[float, float, float]]] = deque(
            maxlen=ODOM_HISTORY)
        self.seq = 0
        self.run_count = 0
        self.last_stamp = -math.inf
        self.reported = ""  # the cause of the hold last logged
        self.publishers: dict[str, zenoh.Publisher] = {}
        self._send_lock = threading.Lock()
        self._rate = (time.monotonic(), 0.0, 0.0)  # (wall, ROS s) at the last stats
        identity = ProcessIdentity()
        # It plays the simulator: its sensor data are signed the same way (sensor_signing.py).
        self.signer = sensor_signer(keys)
        self.description = ServiceDescription(
            name="sim", instance=identity.instance, pid=identity.pid, host=identity.host,
            started=identity.started,
            public_key=self.signer.public_key if self.signer is not None else "").encode()

    # --- wiring ---------------------------------------------------------------------------
    def run(self, stop: threading.Event) -> None:
        ros, node, keys, session = self.ros, self.node, self.keys, self.session
        message_type = (ros.geometry_msgs.TwistStamped if self.p["stamped"]
                        else ros.geometry_msgs.Twist)
        self.cmd_pub = node.create_publisher(message_type, self.p["cmd_vel_topic"],
                                             rosmod.reliable_qos(ros))
        command = message_type()
        if self.p["stamped"]:
            command.header.frame_id = self.p["base_frame"]
        self._command = (command, command.twist if self.p["stamped"] else command)
        sensors = rosmod.sensor_qos(ros)  # best effort matches best-effort and reliable drivers
        node.create_subscription(ros.sensor_msgs.LaserScan, self.p["scan_topic"], self._on_scan,
                                 sensors)
        node.create_subscription(ros.nav_msgs.Odometry, self.p["odom_topic"], self._on_odom,
                                 sensors)
        if self.p["pose_topic"]:
            node.create_subscription(ros.geometry_msgs.PoseWithCovarianceStamped,
                                     self.p["pose_topic"], self._on_localised,
                                     rosmod.reliable_qos(ros))
        if not self.fixed_map:
            node.create_subscription(ros.nav_msgs.OccupancyGrid, self.p["map_topic"],
                                     self._on_map, rosmod.latched_qos(ros))
        if self.frames is not None:
            node.create_subscription(ros.tf2_msgs.TFMessage, "/tf_static", self._on_tf_static,
                                     rosmod.latched_qos(ros, depth=100))
        else:
            log.info("tf2_msgs is not importable: the laser's mounting is the laser_x, laser_y, "
                     "laser_yaw parameters (%g, %g, %g)", *(self.p[k] for k in (
                         "laser_x", "laser_y", "laser_yaw")))
        steady = ros.clock.Clock(clock_type=ros.clock.ClockType.STEADY_TIME)
        node.create_timer(self.guard.lease_s / 4.0, self._tick, clock=steady)
        node.create_timer(1.0 / float(self.p["clock_hz"]), self._publish_clock, clock=steady)
        node.create_timer(1.0, self._publish_stats, clock=steady)
        with contextlib.ExitStack() as entities:
            declare = entities.enter_context
            for key in (keys.clock, keys.laser, keys.pose, keys.sim_stats):
                self.publishers[key] = declare(session.declare_publisher(key))
            declare(session.declare_subscriber(keys.motors, self._on_motors))
            declare(session.liveliness().declare_subscriber(
                keys.runtime_alive, self._on_runtime, history=True))
            declare(session.declare_queryable(keys.map, self._on_map_query))
            declare(session.declare_queryable(
                keys.sim_describe, lambda q: q.reply(keys.sim_describe, self.description)))
            declare(session.declare_queryable(keys.sim_control, self._on_control))
            declare(session.liveliness().declare_token(keys.sim_alive))
            log.info("ROS 2 robot %r: %s, %s → stack; stack → %s%s (lease %g s, inputs %g s)",
                     keys.robot, self.p["scan_topic"], self.p["odom_topic"],
                     self.p["cmd_vel_topic"], " (stamped)" if self.p["stamped"] else "",
                     self.guard.lease_s, self.guard.stale_s)
            executor = rosmod.motor_path_executor(ros)
            executor.add_node(node)
            set_realtime(int(self.p["realtime_priority"]), log)  # every thread, DDS's too
            # A command arrives on a Zenoh thread that needs the GIL, which the executor's
            # thread holds while it runs a timer: by default it is handed over after up to
            # 5 ms; the motor path must not wait for that.
            sys.setswitchinterval(SWITCH_INTERVAL_S)
            try:
                while not stop.is_set():
                    executor.spin_once(timeout_sec=0.05)
            finally:
                self._halt("the bridge is stopping")
                self.publishers.clear()

    # --- ROS → stack ----------------------------------------------------------------------
    def _on_scan(self, msg: Any) -> None:
        entered = time.perf_counter()
        topic = self.p["scan_topic"]
        if self.pose is None:
            self.drops.drop(topic, "no odometry yet: a scan needs the pose it was taken at")
            return
        try:
            self.seq += 1
            scan = conv.scan_to_stack(
                stamp=self._stamp(msg.header.stamp), seq=self.seq, angle_min=msg.angle_min,
                angle_max=msg.angle_max, angle_increment=msg.angle_increment,
                range_min=msg.range_min, range_max=msg.range_max, ranges=msg.ranges,
                pose=(self.pose.x, self.pose.y, self.pose.theta),
                mount=self._mount_of(msg.header.frame_id))
        except conv.BadInput as error:
            self._refuse(topic, error)
            return
        self.guard.heard("laser", time.monotonic())
        self._put(self.keys.laser, scan.encode())
        if self.signer is not None:  # its readers hold it until a signed clock lists it
            self._publish_clock()
        put = time.perf_counter()
        self.tracker.published(scan.seq, put)
        # Per scan for benchmarks/ros2_bench.py (-v): the bridge's own work on the way in.
        log.debug("scan stamped %.6f: %.3f ms in the bridge", scan.stamp, (put - entered) * 1e3)

    def _mount_of(self, frame: str) -> conv.Mount:
        """The mounting of the laser whose scans are in ``frame``: /tf_static's transform
        from the base frame when it links the two, else the laser_* parameters (decided
        once per frame and each time /tf_static changes)."""
        found = self.mounts.get(frame)
        if found is None:
            base = self.p["base_frame"]
            linked = self.frames.mount(base, frame) if self.frames is not None else None
            found = self.mounts[frame] = linked or self.mount
            if self.frames is not None:
                log.info("laser in frame %r mounted at (%.3f m, %.3f m, %.3f rad) on %r: %s",
                         frame, found.x, found.y, found.yaw, base, "from /tf_static" if linked
                         else "the laser_* parameters (/tf_static does not link them)")
        return found

    def _on_tf_static(self, msg: Any) -> None:
        for error in add_message(self.frames, msg):
            self._refuse("/tf_static", error)
        self.mounts.clear()

    def _on_odom(self, msg: Any) -> None:
        pose, twist = msg.pose.pose, msg.twist.twist
        o = pose.orientation
        try:
            raw = conv.odometry_to_pose(
                stamp=self._stamp(msg.header.stamp), x=pose.position.x, y=pose.position.y,
                orientation=(o.x, o.y, o.z, o.w), v=twist.linear.x, lateral=twist.linear.y,
                w=twist.angular.z)
        except conv.BadInput as error:
            self._refuse(self.p["odom_topic"], error)
            return
        self.odom_history.append((raw.stamp, (raw.x, raw.y, raw.theta)))
        x, y, theta = conv.compose(self.correction, (raw.x, raw.y, raw.theta))
        self.pose = Pose(stamp=raw.stamp, x=x, y=y, theta=theta, v=raw.v, w=raw.w,
                         lateral=raw.lateral, controller="ros2")
        self.guard.heard("pose", time.monotonic())
        self._put(self.keys.pose, self.pose.encode())

    def _on_localised(self, msg: Any) -> None:
        pose = msg.pose.pose
        o = pose.orientation
        try:
            located = conv.odometry_to_pose(
                stamp=self._stamp(msg.header.stamp), x=pose.position.x, y=pose.position.y,
                orientation=(o.x, o.y, o.z, o.w), v=0.0, lateral=0.0, w=0.0)
            if not self.odom_history:
                raise conv.BadInput("a localised pose before any odometry")
        except conv.BadInput as error:
            self._refuse(self.p["pose_topic"], error)
            return
        _stamp, then = min(self.odom_history, key=lambda item: abs(item[0] - located.stamp))
        self.correction = conv.map_correction((located.x, located.y, located.theta), then)

    def _on_map(self, msg: Any) -> None:
        info = msg.info
        o = info.origin.orientation
        try:
            self.grid = conv.grid_to_stack(
                name=self.p["map_topic"], version=(self.grid.version + 1 if self.grid else 1),
                resolution=info.resolution, width=info.width, height=info.height,
                origin=(info.origin.position.x, info.origin.position.y,
                        conv.yaw_of(o.x, o.y, o.z, o.w)), data=msg.data)
        except conv.BadInput as error:
            self._refuse(self.p["map_topic"], error)
            return
        log.info("map from %s: %d×%d cells of %.3f m", self.p["map_topic"], info.width,
                 info.height, info.resolution)

    def _refuse(self, topic: str, error: conv.BadInput) -> None:
        """One warning line per topic and kind of problem (its reason without the numbers)
        every few seconds: a driver that sends bad scans at 40 Hz must not flood the log, and
        a second kind of problem must not hide behind the first."""
        reason = str(error)
        self.drops.drop(f"{topic} ({NUMBERS.sub('#', reason)[:48]})", reason)

    def _stamp(self, stamp: Any) -> float:
        """A header stamp in the stack's clock; an unstamped message (0) is taken as now."""
        seconds = rosmod.seconds(stamp)
        return seconds if seconds > 0.0 else max(0.0, self._now())

    def _now(self) -> float:
        return rosmod.seconds(self.node.get_clock().now())

    def _publish_clock(self) -> None:
        now = self._now()
        if now <= 0.0:  # use_sim_time before the first /clock
            return
        if now < self.last_stamp:  # the simulator behind /clock was reset: a new time line
            self.run_count += 1
        self.last_stamp = now
        self._put(self.keys.clock, Clock(stamp=now, rate=self._rate[2],
                                         run=self.run_count).encode())

    def _publish_stats(self) -> None:
        wall, ros_then, _rate = self._rate
        now_wall, now = time.monotonic(), max(0.0, self._now())
        rate = max(0.0, (now - ros_then) / (now_wall - wall)) if ros_then > 0.0 else 0.0
        self._rate = (now_wall, now, min(rate, 1e6))
        p50, p99, samples = self.tracker.percentiles()
        self._put(self.keys.sim_stats, SimStats(
            stamp=now, rate=self._rate[2], steps=self.seq, command_latency_p50_ms=p50,
            command_latency_p99_ms=p99, command_latency_samples=samples).encode())

    def _put(self, key: str, payload: bytes) -> None:
        publisher = self.publishers.get(key)
        if publisher is not None:
            publisher.put(payload, attachment=self.signer.attachment(key, payload)
                          if self.signer is not None else None)

    # --- stack → ROS ----------------------------------------------------------------------
    def _on_motors(self, sample: zenoh.Sample) -> None:
        arrival = time.perf_counter()
        command = decode_sample(MotorCommand, sample, self.stale)
        if command is None:
            return
        moving = command.v != 0.0 or command.w != 0.0
        if moving and command.stamp > 0.0:
            age = self._now() - command.stamp
            if not -self.guard.lease_s <= age <= float(self.p["max_command_age_s"]):
                self.stale.drop(self.keys.motors, f"stale command of {command.source} "
                                f"({age:.2f} s old)")
                return
        v, w = conv.limit_command(command.v, command.w, self.spec.max_speed,
                                  self.spec.max_rotation)
        self._send(*self.guard.command(v, w, time.monotonic()), stamp=command.stamp)
        latency = self.tracker.received(command.seq, arrival)
        if latency is not None:  # per command for benchmarks/ros2_bench.py (-v)
            log.debug("command of the scan stamped %.6f: %.3f ms in the stack, %.3f ms in the "
                      "bridge", command.stamp, latency, (time.perf_counter() - arrival) * 1e3)
        self._report()

    def _on_runtime(self, sample: zenoh.Sample) -> None:
        alive = sample.kind == zenoh.SampleKind.PUT
        self.guard.runtime(alive)
        if not alive:
            self._tick()

    def _tick(self) -> None:
        if self.guard.tick(time.monotonic()):
            self._send(0.0, 0.0)
        self._report()

    def _report(self) -> None:
        """One line when the cause of a hold changes (not each time its age does)."""
        reason, cause = self.guard.reason, self.guard.cause
        if cause != self.reported:
            self.reported = cause
            if reason:
                log.warning("robot held still: %s", reason)
            else:
                log.info("robot driven by the stack")

    def _send(self, v: float, w: float, stamp: float = 0.0) -> None:
        """A Twist; stamped, with the time of the data it was computed from (the scan's
        stamp: a driver's command timeout then counts from the data), or now when unknown.
        One message object, refilled under the lock for each command: building one on a
        thread that had slept cost half as much as publishing it (~80 µs)."""
        with self._send_lock:
            msg, twist = self._command
            if self.p["stamped"]:
                if stamp > 0.0:
                    msg.header.stamp.sec, msg.header.stamp.nanosec = conv.split_seconds(stamp)
                else:
                    msg.header.stamp = self.node.get_clock().now().to_msg()
            twist.linear.x, twist.angular.z = float(v), float(w)
            self.cmd_pub.publish(msg)

    def _halt(self, why: str) -> None:
        """A last zero Twist, waited for until acknowledged (bounded)."""
        self._send(0.0, 0.0)
        self.guard.stopped()
        log.info("robot stopped: %s", why)
        with contextlib.suppress(Exception):
            self.cmd_pub.wait_for_all_acked(self.ros.duration.Duration(seconds=1.0))

    # --- queries --------------------------------------------------------------------------
    def _on_map_query(self, query: zenoh.Query) -> None:
        if self.grid is None:
            query.reply_err(f"no map yet: nothing on {self.p['map_topic']} (or use --map)"
                            .encode())
        else:
            query.reply(self.keys.map, self.grid.encode())

    def _on_control(self, query: zenoh.Query) -> None:
        query.reply(self.keys.sim_control, SimReply(
            ok=False, error="a ROS 2 robot cannot be reset from the stack").encode())


if __name__ == "__main__":
    sys.exit(main())
