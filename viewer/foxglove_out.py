"""jde-nav messages as Foxglove's well-known schemas, logged on foxglove-sdk channels of one
:class:`foxglove.Context` (whose sinks are a live WebSocket server, an MCAP file, or both).

Topics (frames: ``world``, the map's; ``base_link``, the robot's):

====================  ============================  ===================================
``/map``              foxglove.Grid                 occupancy (int8: 0 free, 100 occupied,
                                                    -1 unknown), row 0 at the map origin
``/field``            foxglove.Grid                 Build-Gradient's distance field (float32
                                                    m, NaN impassable)
``/laser``            foxglove.LaserScan            in ``world``, from the pose of the scan
``/tf``               foxglove.FrameTransform       world → base_link
``/robot``            foxglove.PoseInFrame          the robot's pose in ``world``
``/route``            foxglove.SceneUpdate          reference route (yellow) and goal (red)
``/trail``            foxglove.SceneUpdate          where the robot went, coloured by the
                                                    schema in control (Fig. 5 colours)
``/robot_shape``      foxglove.SceneUpdate          robot disc and VFF's security rectangle
``/obstacles``        foxglove.SceneUpdate          movers and the intruder
``/schemas``          JSON (jde.SchemaTree)         states, parents, periods, ages, flags
``/navigation``       JSON (jde.NavigationStatus)   phase, distance left, speed, reason
``/sim``              JSON (jde.SimClock)           sim clock, rate, run, latency figures
====================  ============================  ===================================
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from foxglove import Channel, Context
from foxglove.channels import (
    FrameTransformChannel,
    GridChannel,
    LaserScanChannel,
    PoseInFrameChannel,
    SceneUpdateChannel,
)
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    Grid,
    LaserScan,
    LinePrimitive,
    LinePrimitiveLineType,
    PackedElementField,
    PackedElementFieldNumericType,
    Point3,
    PoseInFrame,
    Quaternion,
    SceneEntity,
    SceneEntityDeletion,
    SceneEntityDeletionType,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector2,
    Vector3,
)
from foxglove.messages import Pose as FoxPose

from jde_runtime.wire import runtime_messages as protocol
from robot_interface import messages as robot_messages
from schemas import navigation_messages as nav
from simulator import sim_messages as simulation
from viewer.render import COLOURS
from viewer.state import SchemaRow

WORLD, BASE = "world", "base_link"
TOPICS = {"/map": "foxglove.Grid", "/field": "foxglove.Grid", "/laser": "foxglove.LaserScan",
          "/tf": "foxglove.FrameTransform", "/robot": "foxglove.PoseInFrame",
          "/route": "foxglove.SceneUpdate", "/trail": "foxglove.SceneUpdate",
          "/robot_shape": "foxglove.SceneUpdate", "/obstacles": "foxglove.SceneUpdate",
          "/schemas": "jde.SchemaTree", "/navigation": "jde.NavigationStatus",
          "/sim": "jde.SimClock"}
"""Every Foxglove topic and its schema name (tests and the README check against this)."""

_SCHEMA_TREE = {
    "title": "jde.SchemaTree", "type": "object",
    "properties": {
        "motor_owner": {"type": "string"}, "sim_stamp": {"type": "number"},
        "schemas": {"type": "array", "items": {"type": "object", "properties": {
            "name": {"type": "string"}, "kind": {"type": "string"},
            "state": {"type": "string"}, "parent": {"type": "string"},
            "period": {"type": "number"}, "alive": {"type": "boolean"},
            "iterations": {"type": "integer"}, "age_s": {"type": ["number", "null"]},
            "last_ms": {"type": "number"},
            "flags": {"type": "array", "items": {"type": "string"}}}}}}}
_NAVIGATION = {
    "title": "jde.NavigationStatus", "type": "object",
    "properties": {"goal_id": {"type": "integer"}, "phase": {"type": "string"},
                   "reason": {"type": "string"}, "message": {"type": "string"},
                   "goal_x": {"type": "number"}, "goal_y": {"type": "number"},
                   "distance_left": {"type": ["number", "null"]}, "speed": {"type": "number"},
                   "in_control": {"type": "string"}, "stamp": {"type": "number"},
                   "elapsed_s": {"type": "number"}}}
_SIM = {
    "title": "jde.SimClock", "type": "object",
    "properties": {"stamp": {"type": "number"}, "rate": {"type": "number"},
                   "run": {"type": "integer"}, "latency_p50_ms": {"type": "number"},
                   "latency_p99_ms": {"type": "number"}, "latency_samples": {"type": "integer"}}}


def _colour(rgb: tuple[int, int, int], alpha: float = 1.0) -> Color:
    return Color(r=rgb[0] / 255.0, g=rgb[1] / 255.0, b=rgb[2] / 255.0, a=alpha)


def _yaw(theta: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(theta / 2.0), w=math.cos(theta / 2.0))


def _pose(x: float, y: float, theta: float = 0.0, z: float = 0.0) -> FoxPose:
    return FoxPose(position=Vector3(x=x, y=y, z=z), orientation=_yaw(theta))


def _stamp(wall: float) -> Timestamp:
    return Timestamp.from_epoch_secs(wall)


def _ns(wall: float) -> int:
    return int(wall * 1e9)


class FoxgloveOut:
    """Converts and logs. Every method takes the wall time of the data (s since the epoch),
    used both as the message timestamp and as the log time."""

    def __init__(self, context: Context) -> None:
        self.map_channel = GridChannel("/map", context=context)
        self.field_channel = GridChannel("/field", context=context)
        self.laser_channel = LaserScanChannel("/laser", context=context)
        self.tf_channel = FrameTransformChannel("/tf", context=context)
        self.robot_channel = PoseInFrameChannel("/robot", context=context)
        self.route_channel = SceneUpdateChannel("/route", context=context)
        self.trail_channel = SceneUpdateChannel("/trail", context=context)
        self.shape_channel = SceneUpdateChannel("/robot_shape", context=context)
        self.obstacle_channel = SceneUpdateChannel("/obstacles", context=context)
        self.schema_channel = Channel("/schemas", schema=_SCHEMA_TREE, context=context)
        self.navigation_channel = Channel("/navigation", schema=_NAVIGATION, context=context)
        self.sim_channel = Channel("/sim", schema=_SIM, context=context)
        self._trail_epoch = -1
        self._trail_segments = 0
        self._trail_last: tuple[float, float, str] | None = None
        self._shape_key: tuple[Any, ...] | None = None

    # --- grids ------------------------------------------------------------------------------
    def occupancy(self, grid: robot_messages.OccupancyGrid, wall: float) -> None:
        cells = grid.cells_array()
        values = np.full(cells.shape, -1, np.int8)
        values[cells == 0] = 0
        values[cells == 1] = 100
        self.map_channel.log(self._grid(values, grid.resolution, grid.origin_x, grid.origin_y,
                                        "occupancy", PackedElementFieldNumericType.Int8, wall),
                             log_time=_ns(wall))

    def field(self, gradient: nav.GradientField, wall: float) -> None:
        if gradient.width and gradient.field:
            values = gradient.field_array().astype(np.float32)
            values = np.where(np.isfinite(values), values, np.nan).astype(np.float32)
            self.field_channel.log(self._grid(values, gradient.resolution, gradient.origin_x,
                                              gradient.origin_y, "distance",
                                              PackedElementFieldNumericType.Float32, wall),
                                   log_time=_ns(wall))
        self.route(gradient, wall)

    @staticmethod
    def _grid(values: np.ndarray, resolution: float, x0: float, y0: float, name: str,
              kind: PackedElementFieldNumericType, wall: float) -> Grid:
        height, width = values.shape
        size = values.dtype.itemsize
        return Grid(timestamp=_stamp(wall), frame_id=WORLD, pose=_pose(x0, y0),
                    column_count=width, cell_size=Vector2(x=resolution, y=resolution),
                    row_stride=width * size, cell_stride=size,
                    fields=[PackedElementField(name=name, offset=0, type=kind)],
                    data=np.ascontiguousarray(values).tobytes())

    def route(self, gradient: nav.GradientField, wall: float) -> None:
        points = [Point3(x=float(x), y=float(y), z=0.02)
                  for x, y in (gradient.route_array() if gradient.route else [])]
        lines = [LinePrimitive(type=LinePrimitiveLineType.LineStrip, thickness=0.06,
                               points=points, color=_colour(COLOURS["route"]))] if points else []
        goal = SpherePrimitive(pose=_pose(gradient.goal_x, gradient.goal_y, z=0.05),
                               size=Vector3(x=0.3, y=0.3, z=0.1),
                               color=_colour(COLOURS["goal"], 0.8))
        entity = SceneEntity(timestamp=_stamp(wall), frame_id=WORLD, id="route", lines=lines,
                             spheres=[goal])
        self.route_channel.log(SceneUpdate(entities=[entity]), log_time=_ns(wall))

    # --- robot ------------------------------------------------------------------------------
    def scan(self, scan: robot_messages.LaserScan, wall: float) -> None:
        ranges = scan.ranges_array().astype(np.float64)
        ranges[ranges >= scan.range_max] = math.nan  # no echo: nothing to draw
        end = scan.angle_min + scan.angle_increment * (scan.count - 1)
        self.laser_channel.log(LaserScan(
            timestamp=_stamp(wall), frame_id=WORLD, pose=_pose(scan.x, scan.y, scan.theta),
            start_angle=scan.angle_min, end_angle=end, ranges=ranges.tolist()),
            log_time=_ns(wall))

    def pose(self, pose: robot_messages.Pose, wall: float) -> None:
        self.tf_channel.log(FrameTransform(
            timestamp=_stamp(wall), parent_frame_id=WORLD, child_frame_id=BASE,
            translation=Vector3(x=pose.x, y=pose.y, z=0.0), rotation=_yaw(pose.theta)),
            log_time=_ns(wall))
        self.robot_channel.log(PoseInFrame(timestamp=_stamp(wall), frame_id=WORLD,
                                           pose=_pose(pose.x, pose.y, pose.theta)),
                               log_time=_ns(wall))

    def robot_shape(self, radius: float, security: dict[str, Any] | None,
                    controller: str, wall: float,
                    footprint: Sequence[Sequence[float]] = ()) -> None:
        """The robot (coloured by who drives: its disc, or the outline of its ``footprint``
        polygon) and VFF's rectangle, in base_link; logged only when something about them
        changed."""
        outline = tuple(map(tuple, footprint))
        key = (radius, outline, tuple(sorted((security or {}).items())), controller)
        if key == self._shape_key:
            return
        self._shape_key = key
        colour = COLOURS.get(controller, COLOURS["other"]) if controller else (90, 90, 90)
        cylinders, lines = [], []
        if outline:
            lines.append(LinePrimitive(
                type=LinePrimitiveLineType.LineLoop, thickness=0.04,
                points=[Point3(x=x, y=y, z=0.1) for x, y in outline],
                color=_colour(colour, 0.9)))
        else:
            cylinders.append(CylinderPrimitive(
                pose=_pose(0.0, 0.0, z=0.1), size=Vector3(x=2 * radius, y=2 * radius, z=0.2),
                bottom_scale=1.0, top_scale=1.0, color=_colour(colour, 0.9)))
        if security is not None:
            front, back, half = security["front"], security["back"], security["half_width"]
            corners = [(-back, -half), (front, -half), (front, half), (-back, half)]
            lines.append(LinePrimitive(
                type=LinePrimitiveLineType.LineLoop, thickness=0.03,
                points=[Point3(x=x, y=y, z=0.05) for x, y in corners],
                color=_colour(COLOURS["vff"], 1.0 if security.get("invaded") else 0.6)))
        entity = SceneEntity(timestamp=_stamp(wall), frame_id=BASE, id="robot",
                             frame_locked=True, cylinders=cylinders, lines=lines)
        self.shape_channel.log(SceneUpdate(entities=[entity]), log_time=_ns(wall))

    def forget_shape(self) -> None:
        """Log the robot shape again at the next call (a new subscriber)."""
        self._shape_key = None

    def trail(self, epoch: int, start: int, points: list[tuple[float, float, int]],
              owners: list[str], wall: float) -> None:
        """New trail points as one more line entity (so the file holds each point once);
        a cleared trail deletes every entity first."""
        update_deletions = []
        if epoch != self._trail_epoch or start == 0:
            if self._trail_segments:
                update_deletions.append(SceneEntityDeletion(
                    timestamp=_stamp(wall), type=SceneEntityDeletionType.All))
            self._trail_epoch, self._trail_segments, self._trail_last = epoch, 0, None
        if not points and not update_deletions:
            return
        vertices = ([self._trail_last] if self._trail_last is not None else []) + [
            (x, y, owners[index] if 0 <= index < len(owners) else "") for x, y, index in points]
        entities = []
        if len(vertices) >= 2:
            entities.append(SceneEntity(
                timestamp=_stamp(wall), frame_id=WORLD, id=f"trail-{self._trail_segments}",
                lines=[LinePrimitive(
                    type=LinePrimitiveLineType.LineStrip, thickness=0.08,
                    points=[Point3(x=x, y=y, z=0.01) for x, y, _ in vertices],
                    colors=[_colour(COLOURS.get(owner, COLOURS["other"]))
                            for _, _, owner in vertices])]))
            self._trail_segments += 1
        if vertices:
            self._trail_last = vertices[-1]
        self.trail_channel.log(SceneUpdate(deletions=update_deletions, entities=entities),
                               log_time=_ns(wall))

    def obstacles(self, movers: simulation.MoverStates | None, intruder: robot_messages.Pose | None,
                  intruder_radius: float, wall: float) -> None:
        cylinders, cubes = [], []
        grey = Color(r=0.33, g=0.43, b=0.48, a=0.9)
        if movers is not None:
            for shape, row in zip(movers.shapes, movers.poses_array().tolist(), strict=False):
                x, y, theta, a, b = row
                if shape == "circle":
                    cylinders.append(CylinderPrimitive(
                        pose=_pose(x, y, z=0.25), size=Vector3(x=2 * a, y=2 * a, z=0.5),
                        bottom_scale=1.0, top_scale=1.0, color=grey))
                else:
                    cubes.append(CubePrimitive(pose=_pose(x, y, theta, z=0.25),
                                               size=Vector3(x=a, y=b, z=0.5), color=grey))
        if intruder is not None:
            cylinders.append(CylinderPrimitive(
                pose=_pose(intruder.x, intruder.y, z=0.15),
                size=Vector3(x=2 * intruder_radius, y=2 * intruder_radius, z=0.3),
                bottom_scale=1.0, top_scale=1.0, color=Color(r=0.42, g=0.11, b=0.6, a=0.9)))
        entity = SceneEntity(timestamp=_stamp(wall), frame_id=WORLD, id="obstacles",
                             cylinders=cylinders, cubes=cubes)
        self.obstacle_channel.log(SceneUpdate(entities=[entity]), log_time=_ns(wall))

    # --- JSON -------------------------------------------------------------------------------
    def schemas(self, rows: list[SchemaRow], motor_owner: str, sim_stamp: float | None,
                wall: float) -> None:
        self.schema_channel.log({"motor_owner": motor_owner, "sim_stamp": sim_stamp,
                                 "schemas": [row.to_json() for row in rows]},
                                log_time=_ns(wall))

    def navigation(self, status: nav.NavigationStatus, wall: float) -> None:
        message = status.to_obj()
        if not math.isfinite(message["distance_left"]):
            message["distance_left"] = None
        self.navigation_channel.log(message, log_time=_ns(wall))

    def sim(self, clock: protocol.Clock, stats: simulation.SimStats | None, wall: float) -> None:
        message: dict[str, Any] = {"stamp": clock.stamp, "rate": clock.rate, "run": clock.run}
        if stats is not None and stats.command_latency_samples > 0:  # no figure is not 0 ms
            message.update(latency_p50_ms=stats.command_latency_p50_ms,
                           latency_p99_ms=stats.command_latency_p99_ms,
                           latency_samples=stats.command_latency_samples)
        self.sim_channel.log(message, log_time=_ns(wall))

