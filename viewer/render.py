"""What the web page receives: JSON messages built from a :class:`~viewer.state.Snapshot`.

The map and the distance field travel as PNG images (the field in the grey of the paper's
Fig. 5, :func:`navigation.figure.field_image`), only when they change; everything else is a
small ``frame`` a few times per wall second, with only the trail points the page has not got.
"""

from __future__ import annotations

import base64
import io
import math
from typing import Any

import numpy as np
from PIL import Image

from maps import OccupancyMap
from navigation import figure
from robot_interface.messages import LaserScan, OccupancyGrid, Pose
from schemas.navigation_messages import GradientField
from viewer.state import Snapshot

FREE, OCCUPIED, UNKNOWN = (250, 250, 250), (45, 45, 45), (190, 190, 190)
COLOURS = {"route": figure.ROUTE, "follow-gradient": figure.FOLLOW, "vff": figure.VFF,
           "other": figure.OTHER, "goal": figure.GOAL}
"""The paper's Fig. 5 colours (RGB), shared with the page so both draw the same figure."""


def _png(rgb: np.ndarray) -> str:
    buffer = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgb), "RGB").save(buffer, format="PNG", optimize=False)
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def map_message(grid: OccupancyGrid, serial: int) -> dict[str, Any]:
    """The map as an image (row 0 at the top), with what places it in the world."""
    cells = grid.cells_array()
    rgb = np.empty(cells.shape + (3,), np.uint8)
    rgb[:] = UNKNOWN
    rgb[cells == 0] = FREE
    rgb[cells == 1] = OCCUPIED
    return {"type": "map", "serial": serial, "name": grid.name, "version": grid.version,
            "resolution": grid.resolution, "width": grid.width, "height": grid.height,
            "origin": [grid.origin_x, grid.origin_y], "png": _png(rgb[::-1])}


def field_message(gradient: GradientField | None, grid: OccupancyGrid | None,
                  serial: int) -> dict[str, Any]:
    """The distance field image, the reference route and the goal; an empty field message
    (no ``png``) when there is none any more."""
    if gradient is None:
        return {"type": "field", "serial": serial, "goal_id": 0}
    message: dict[str, Any] = {
        "type": "field", "serial": serial, "goal_id": gradient.goal_id,
        "status": gradient.status, "goal": [gradient.goal_x, gradient.goal_y],
        "route": [round(float(v), 3) for v in gradient.route_array().ravel()]
        if gradient.route else []}
    if gradient.width and gradient.field:
        blocked = None
        if grid is not None and (grid.height, grid.width) == (gradient.height, gradient.width):
            blocked = OccupancyMap.from_message(grid).solid
        message.update(png=_png(figure.field_image(gradient.field_array(), blocked)),
                       resolution=gradient.resolution, width=gradient.width,
                       height=gradient.height, origin=[gradient.origin_x, gradient.origin_y])
    return message


def laser_points(scan: LaserScan, stride: int = 1) -> list[float]:
    """World x, y of every echo (a flat list, cm precision), from the pose the scan carries."""
    ranges = scan.ranges_array()[::stride].astype(np.float64)
    angles = scan.theta + scan.angle_min + scan.angle_increment * np.arange(
        0, scan.count, stride)[:len(ranges)]
    echo = ranges < scan.range_max
    xs = scan.x + ranges[echo] * np.cos(angles[echo])
    ys = scan.y + ranges[echo] * np.sin(angles[echo])
    return np.round(np.column_stack((xs, ys)).ravel(), 2).tolist()


def _pose(pose: Pose | None) -> dict[str, Any] | None:
    if pose is None:
        return None
    return {"x": round(pose.x, 3), "y": round(pose.y, 3), "theta": round(pose.theta, 4),
            "v": round(pose.v, 3), "w": round(pose.w, 3), "controller": pose.controller,
            "collisions": pose.collisions, "stamp": pose.stamp}


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def frame_message(snap: Snapshot, trail: tuple[int, int, list, list[str]],
                  radii: tuple[float, float]) -> dict[str, Any]:
    """One frame: clock, robot, laser, movers, intruder, security rectangle, navigation
    status, schema tree, the new trail points. ``radii``: robot and intruder radius, m (the
    robot's as the stack describes it when it does, with its polygon)."""
    epoch, start, points, owners = trail
    clock, status, stats = snap.clock, snap.status, snap.stats
    movers = []
    if snap.movers is not None:
        for name, shape, row in zip(snap.movers.names, snap.movers.shapes,
                                    snap.movers.poses_array().tolist(), strict=False):
            movers.append({"name": name, "shape": shape, "x": row[0], "y": row[1],
                           "theta": row[2], "a": row[3], "b": row[4]})
    intruder = _pose(snap.intruder)
    if intruder is not None:
        intruder["radius"] = radii[1]
    radius, footprint = snap.body or (radii[0], [])
    return {
        "type": "frame", "wall": snap.wall,
        "data_age_s": (snap.wall - snap.last_sample_wall) if snap.last_sample_wall else None,
        "clock": None if clock is None else {"stamp": clock.stamp, "rate": clock.rate,
                                             "run": clock.run},
        "pose": _pose(snap.pose), "robot_radius": radius, "robot_footprint": footprint,
        "laser": laser_points(snap.scan) if snap.scan is not None else [],
        "movers": movers, "intruder": intruder, "security": snap.security,
        "nav": None if status is None else {**status.to_obj(),
                                            "distance_left": _finite(status.distance_left)},
        "stats": None if stats is None else {
            "rate": stats.rate, "latency_p50_ms": stats.command_latency_p50_ms,
            "latency_p99_ms": stats.command_latency_p99_ms,
            "latency_samples": stats.command_latency_samples},
        "tree": [row.to_json() for row in snap.tree], "motor_owner": snap.motor_owner,
        "trail": {"epoch": epoch, "start": start, "owners": owners,
                  "points": [round(v, 3) if i % 3 != 2 else v
                             for point in points for i, v in enumerate(point)]},
    }
