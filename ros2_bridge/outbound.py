"""The stack's messages as ROS 2 messages, for ``jde ros2 expose``: one builder per topic.

Each takes the ROS modules (:func:`ros2_bridge.ros.load`), the frames, the ROS stamp (s) and
the stack message, and returns the ROS message; the numbers come from
:mod:`ros2_bridge.conversions`. Frames follow REP-105: the map in ``map``, the odometry in
``odom`` (the stack's pose is the pose on the map, so odom coincides with map), the robot and
its laser (at its centre) in ``base_link``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

from jde_runtime.wire.runtime_messages import SchemaInfo, TreeReply
from robot_interface.messages import LaserScan, OccupancyGrid, Pose
from ros2_bridge import conversions as conv
from schemas.navigation_messages import GradientField, NavigationStatus
from simulator.sim_messages import MoverStates

OK, WARN, ERROR = "OK", "WARN", "ERROR"  # diagnostic_msgs/DiagnosticStatus levels
MARKER_NS = "jde"


@dataclass(frozen=True)
class Frames:
    map: str = "map"
    odom: str = "odom"
    base: str = "base_link"


def _header(header: Any, frame: str, stamp: float) -> None:
    header.frame_id = frame
    header.stamp.sec, header.stamp.nanosec = conv.split_seconds(max(0.0, stamp))


def _orientation(quaternion: Any, yaw: float) -> None:
    quaternion.x, quaternion.y, quaternion.z, quaternion.w = conv.quaternion_of(yaw)


def scan(ros: SimpleNamespace, frames: Frames, stamp: float, message: LaserScan) -> Any:
    out = ros.sensor_msgs.LaserScan()
    _header(out.header, frames.base, stamp)
    out.angle_min, out.angle_max, out.angle_increment, ranges = conv.stack_scan_ranges(message)
    out.range_min, out.range_max = 0.0, message.range_max
    out.ranges = ranges.tolist()
    return out


def odometry(ros: SimpleNamespace, frames: Frames, stamp: float, pose: Pose) -> Any:
    out = ros.nav_msgs.Odometry()
    _header(out.header, frames.odom, stamp)
    out.child_frame_id = frames.base
    out.pose.pose.position.x, out.pose.pose.position.y = pose.x, pose.y
    _orientation(out.pose.pose.orientation, pose.theta)
    out.twist.twist.linear.x, out.twist.twist.linear.y = pose.v, pose.lateral
    out.twist.twist.angular.z = pose.w
    return out


def transform(ros: SimpleNamespace, frames: Frames, stamp: float, pose: Pose) -> Any:
    """tf2_msgs/TFMessage odom → base_link."""
    moved = ros.geometry_msgs.TransformStamped()
    _header(moved.header, frames.odom, stamp)
    moved.child_frame_id = frames.base
    moved.transform.translation.x, moved.transform.translation.y = pose.x, pose.y
    _orientation(moved.transform.rotation, pose.theta)
    return ros.tf2_msgs.TFMessage(transforms=[moved])


def map_to_odom(ros: SimpleNamespace, frames: Frames, stamp: float) -> Any:
    """tf2_msgs/TFMessage map → odom, the identity: the stack's pose is the pose on the map."""
    same = ros.geometry_msgs.TransformStamped()
    _header(same.header, frames.map, stamp)
    same.child_frame_id = frames.odom
    same.transform.rotation.w = 1.0
    return ros.tf2_msgs.TFMessage(transforms=[same])


def grid(ros: SimpleNamespace, frames: Frames, stamp: float, message: OccupancyGrid) -> Any:
    out = ros.nav_msgs.OccupancyGrid()
    _header(out.header, frames.map, stamp)
    out.info.map_load_time = out.header.stamp
    out.info.resolution = message.resolution
    out.info.width, out.info.height = message.width, message.height
    out.info.origin.position.x, out.info.origin.position.y = message.origin_x, message.origin_y
    out.info.origin.orientation.w = 1.0
    out.data = conv.stack_to_grid_data(message).tolist()
    return out


def path(ros: SimpleNamespace, frames: Frames, stamp: float, gradient: GradientField) -> Any:
    """nav_msgs/Path of the reference route, each pose heading along the route."""
    out = ros.nav_msgs.Path()
    _header(out.header, frames.map, stamp)
    points = gradient.route_array() if gradient.route else []
    poses = []
    for i, (x, y) in enumerate(points):
        nx, ny = points[min(i + 1, len(points) - 1)]
        px, py = points[max(i - 1, 0)]
        pose = ros.geometry_msgs.PoseStamped()
        pose.header = out.header
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        _orientation(pose.pose.orientation, math.atan2(float(ny - py), float(nx - px)))
        poses.append(pose)
    out.poses = poses
    return out


def _status(ros: SimpleNamespace, name: str, level: str, message: str, hardware: str,
            values: dict[str, object]) -> Any:
    kind = ros.diagnostic_msgs.DiagnosticStatus
    status = kind(level=getattr(kind, level), name=name, message=message, hardware_id=hardware)
    status.values = [ros.diagnostic_msgs.KeyValue(key=key, value=str(value))
                     for key, value in values.items()]
    return status


def _schema_status(ros: SimpleNamespace, robot: str, info: SchemaInfo) -> Any:
    if not info.alive:
        level, text = ERROR, f"{info.state} (its process is DEAD)"
    elif info.stale:
        level, text = WARN, f"{info.state} (STALE: its iterations stopped)"
    else:
        level, text = OK, info.state
    return _status(ros, f"jde/{info.name}", level, text, robot, {
        "state": info.state, "kind": info.kind, "parent": info.parent or "-",
        "period_s": f"{info.period:g}", "iterations": info.iterations,
        "last_iteration_ms": f"{info.last_duration_s * 1000:.2f}", "restarts": info.restarts})


def diagnostics(ros: SimpleNamespace, stamp: float, robot: str, tree: TreeReply | None,
                status: NavigationStatus | None) -> Any:
    """One status per schema (OK, WARN when STALE, ERROR when DEAD), the motors and the
    navigation (WARN when it failed)."""
    out = ros.diagnostic_msgs.DiagnosticArray()
    _header(out.header, "", stamp)
    statuses = []
    if tree is None:
        statuses.append(_status(ros, "jde/runtime", ERROR, "the runtime does not answer",
                                robot, {}))
    else:
        statuses += [_schema_status(ros, robot, info) for info in tree.schemas]
        held = tree.motors_held
        statuses.append(_status(ros, "jde/motors", WARN if held else OK,
                                f"held still: {held}" if held else
                                f"driven by {tree.motor_owner or 'nobody'}", robot,
                                {"owner": tree.motor_owner or "-", "held": held or "-"}))
    if status is not None:
        level = WARN if status.phase == "failed" else OK
        text = status.phase + (f": {status.reason} {status.message}".rstrip()
                               if status.phase == "failed" else "")
        statuses.append(_status(ros, "jde/navigation/status", level, text, robot, {
            "goal_id": status.goal_id, "goal": f"{status.goal_x:g} {status.goal_y:g}",
            "distance_left_m": f"{status.distance_left:.2f}", "speed": f"{status.speed:.2f}",
            "in_control": status.in_control or "-", "elapsed_s": f"{status.elapsed_s:.1f}"}))
    out.status = statuses
    return out


def _marker(ros: SimpleNamespace, frame: str, stamp: float, ident: int, kind: str,
            colour: tuple[float, float, float, float]) -> Any:
    marker = ros.visualization_msgs.Marker()
    _header(marker.header, frame, stamp)
    marker.ns, marker.id = MARKER_NS, ident
    marker.type = getattr(ros.visualization_msgs.Marker, kind)
    marker.action = ros.visualization_msgs.Marker.ADD
    marker.pose.orientation.w = 1.0
    marker.color.r, marker.color.g, marker.color.b, marker.color.a = colour
    return marker


def markers(ros: SimpleNamespace, frames: Frames, stamp: float, *,
            rectangle: dict[str, float] | None, movers: MoverStates | None,
            goal: tuple[float, float] | None) -> Any:
    """VFF's security rectangle (base_link; red while invaded), the movers and the goal (map);
    a DELETEALL first so what is gone disappears."""
    clear = ros.visualization_msgs.Marker(action=ros.visualization_msgs.Marker.DELETEALL)
    clear.ns = MARKER_NS
    items = [clear]
    if rectangle is not None:
        invaded = rectangle.get("invaded", False)
        box = _marker(ros, frames.base, stamp, 1, "LINE_STRIP",
                      (1.0, 0.2, 0.1, 1.0) if invaded else (0.9, 0.6, 0.1, 1.0))
        front, back, half = rectangle["front"], rectangle["back"], rectangle["half_width"]
        corners = [(front, half), (-back, half), (-back, -half), (front, -half), (front, half)]
        box.points = [ros.geometry_msgs.Point(x=float(x), y=float(y)) for x, y in corners]
        box.scale.x = 0.03
        items.append(box)
    if goal is not None:
        ring = _marker(ros, frames.map, stamp, 2, "CYLINDER", (0.8, 0.0, 0.0, 0.8))
        ring.pose.position.x, ring.pose.position.y = goal
        ring.scale.x = ring.scale.y = 0.4
        ring.scale.z = 0.05
        items.append(ring)
    if movers is not None:
        for i, (shape, row) in enumerate(zip(movers.shapes, movers.poses_array(), strict=False)):
            x, y, heading, size0, size1 = (float(v) for v in row)
            circle = shape == "circle"
            body = _marker(ros, frames.map, stamp, 100 + i, "CYLINDER" if circle else "CUBE",
                           (0.5, 0.5, 0.5, 0.9))
            body.pose.position.x, body.pose.position.y, body.pose.position.z = x, y, 0.5
            _orientation(body.pose.orientation, heading)
            body.scale.x, body.scale.y = (2 * size0, 2 * size0) if circle else (size0, size1)
            body.scale.z = 1.0
            items.append(body)
    return ros.visualization_msgs.MarkerArray(markers=items)
