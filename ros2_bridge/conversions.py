"""ROS 2 messages ↔ the stack's robot interface, as pure functions of plain values.

No rclpy here: the nodes (:mod:`ros2_bridge.robot`, :mod:`ros2_bridge.expose`) take the
fields out of the ROS messages and call these, so every rule (what is no echo, what is a bad
scan, how a quaternion becomes a heading) is tested without ROS. Conventions are REP-103
(x forward, y left, z up, angles counter-clockwise) and REP-105 (map → odom → base_link).
A bad input raises :class:`BadInput` with a one-line reason; the node warns and drops it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from jde_runtime.wire.codec import MAX_COORD, pack_array
from maps.loader import FREE, OCCUPIED, UNKNOWN
from robot_interface.messages import LaserScan, OccupancyGrid, Pose

MAX_BEAMS = 100_000  # the stack's LaserScan bound (and the issue's)
MAX_RANGE = 1000.0  # m, the stack's range_max bound
MAX_STACK_INCREMENT = 1.0  # rad, the stack's angle_increment bound
OCCUPIED_THRESHOLD = 65  # ROS occupancy ≥ this is a wall (map_server's occupied_thresh 0.65)


class BadInput(ValueError):
    """A ROS message the stack cannot use; the text says why, in one line."""


@dataclass(frozen=True)
class Mount:
    """Where the laser sits on the robot: base_link → laser frame (m, m, rad)."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    @property
    def centred(self) -> bool:
        return self.x == 0.0 and self.y == 0.0


def stamp_seconds(sec: int, nanosec: int) -> float:
    """A ROS ``builtin_interfaces/Time`` as seconds."""
    return sec + nanosec * 1e-9


def split_seconds(seconds: float) -> tuple[int, int]:
    """Seconds → (sec, nanosec) of a ROS time, nanosec in [0, 1e9)."""
    total = round(seconds * 1e9)
    return total // 1_000_000_000, total % 1_000_000_000


def yaw_of(qx: float, qy: float, qz: float, qw: float) -> float:
    """The heading (rad, about z) of a quaternion (need not be normalised)."""
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def quaternion_of(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw`` rad about z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


def _finite(what: str, values: Sequence[float]) -> None:
    if not all(math.isfinite(v) for v in values):
        raise BadInput(f"{what} holds NaN or inf")
    if not all(abs(v) <= MAX_COORD for v in values):
        raise BadInput(f"{what} is beyond ±{MAX_COORD:g}")


# ------------------------------------------------------------------------------------------
# Laser
# ------------------------------------------------------------------------------------------
def check_scan_geometry(angle_min: float, angle_max: float, angle_increment: float,
                        range_max: float, count: int) -> None:
    """Raise :class:`BadInput` for a scan whose angles and ranges do not describe a scan."""
    if not all(math.isfinite(v) for v in (angle_min, angle_max, angle_increment, range_max)):
        raise BadInput("scan angles or range_max are NaN or inf")
    if angle_increment <= 0.0:
        raise BadInput(f"scan angle_increment must be > 0 rad, got {angle_increment:g}")
    if not 1 <= count <= MAX_BEAMS:
        raise BadInput(f"scan has {count} beams, expected 1 to {MAX_BEAMS}")
    if range_max <= 0.0:
        raise BadInput(f"scan range_max must be > 0 m, got {range_max:g}")
    # Drivers differ by one beam on whether angle_max is included (a full turn repeats its
    # first beam or not); more than that is a scan whose ranges are not its angles.
    expected = (angle_max - angle_min) / angle_increment + 1.0
    if abs(count - expected) > 1.0 + 1e-6 * expected:
        raise BadInput(f"scan has {count} ranges but its angles ({angle_min:.4f} to "
                       f"{angle_max:.4f} rad by {angle_increment:.6f}) make {expected:.0f}")


def echo_ranges(ranges: Sequence[float] | np.ndarray, range_min: float, range_max: float,
                no_echo: float) -> np.ndarray:
    """float32 ranges where inf, NaN and readings outside [range_min, range_max] are
    ``no_echo`` (the stack's "nothing there"). Few array operations: this runs for every scan
    on the motor path (a NaN fails both comparisons, an inf the upper one)."""
    values = np.asarray(ranges, dtype=np.float32)
    valid = (values >= max(range_min, 0.0)) & (values <= range_max)
    out = np.where(valid, values, np.float32(no_echo))
    return np.minimum(out, np.float32(no_echo)) if range_max > no_echo else out


def scan_to_stack(*, stamp: float, seq: int, angle_min: float, angle_max: float,
                  angle_increment: float, range_min: float, range_max: float,
                  ranges: Sequence[float] | np.ndarray, pose: tuple[float, float, float],
                  mount: Mount = Mount()) -> LaserScan:
    """A ROS ``sensor_msgs/LaserScan`` as the stack's scan from the robot centre, taken at
    ``pose`` (x, y, theta in the map frame). A laser off the centre is re-projected onto
    beams from the centre (the nearest echo per beam)."""
    count = len(ranges)
    check_scan_geometry(angle_min, angle_max, angle_increment, range_max, count)
    no_echo = min(float(range_max), MAX_RANGE)
    values = echo_ranges(ranges, range_min, range_max, no_echo)
    start = wrap(angle_min + mount.yaw)
    increment = angle_increment
    if not mount.centred or increment > MAX_STACK_INCREMENT:
        start, increment, values = _recentre(values, start, increment, mount, no_echo)
    x, y, theta = pose
    return LaserScan(stamp=stamp, seq=seq, angle_min=start, angle_increment=increment,
                     range_max=no_echo, count=len(values), ranges=pack_array(values),
                     x=x, y=y, theta=wrap(theta))


def _recentre(values: np.ndarray, start: float, increment: float, mount: Mount,
              no_echo: float) -> tuple[float, float, np.ndarray]:
    """Beams from the robot centre over the same span, at most MAX_STACK_INCREMENT apart,
    each the nearest echo whose direction falls in it."""
    split = max(1, math.ceil(increment / MAX_STACK_INCREMENT - 1e-9))
    step = increment / split
    beams = (len(values) - 1) * split + 1
    full_turn = len(values) * increment >= 2.0 * math.pi - 1e-6
    if full_turn:
        beams = len(values) * split
    angles = start + increment * np.arange(len(values))
    echo = values < no_echo
    px = mount.x + values * np.cos(angles)
    py = mount.y + values * np.sin(angles)
    bearing = np.arctan2(py, px)
    distance = np.hypot(px, py)
    index = np.rint(((bearing - start) % (2.0 * math.pi)) / step).astype(np.int64)
    if full_turn:
        index %= beams
    keep = echo & (index < beams) & (distance < no_echo)
    out = np.full(beams, no_echo, dtype=np.float32)
    np.minimum.at(out, index[keep], distance[keep].astype(np.float32))
    return start, step, out


def stack_scan_ranges(scan: LaserScan) -> tuple[float, float, float, np.ndarray]:
    """The stack's scan as ROS LaserScan fields: angle_min, angle_max, angle_increment and
    ranges (float32, no echo → +inf, as REP-117 says)."""
    ranges = scan.ranges_array().astype(np.float32)
    ranges = np.where(ranges >= scan.range_max, np.float32(np.inf), ranges)
    angle_max = scan.angle_min + scan.angle_increment * (scan.count - 1)
    return scan.angle_min, angle_max, scan.angle_increment, ranges


# ------------------------------------------------------------------------------------------
# Pose
# ------------------------------------------------------------------------------------------
def odometry_to_pose(*, stamp: float, x: float, y: float, orientation: Sequence[float],
                     v: float, lateral: float, w: float) -> Pose:
    """``nav_msgs/Odometry`` (pose in its frame, twist in base_link: REP-105) as the pose on
    the map."""
    _finite("odometry", [x, y, *orientation, v, lateral, w])
    if not any(orientation):
        raise BadInput("odometry orientation is the zero quaternion")
    return Pose(stamp=stamp, x=x, y=y, theta=yaw_of(*orientation), v=v, w=w, lateral=lateral)


def compose(a: tuple[float, float, float], b: tuple[float, float, float]
            ) -> tuple[float, float, float]:
    """SE(2) a ∘ b: the pose b, given in frame a, in a's parent frame."""
    ax, ay, at = a
    bx, by, bt = b
    c, s = math.cos(at), math.sin(at)
    return ax + c * bx - s * by, ay + s * bx + c * by, wrap(at + bt)


def inverse(a: tuple[float, float, float]) -> tuple[float, float, float]:
    ax, ay, at = a
    c, s = math.cos(at), math.sin(at)
    return -c * ax - s * ay, s * ax - c * ay, wrap(-at)


def map_correction(localised: tuple[float, float, float],
                   odom_then: tuple[float, float, float]) -> tuple[float, float, float]:
    """map → odom from a localiser's pose on the map (e.g. AMCL's) and the odometry's pose at
    the same instant: every later odometry pose composed with it is the pose on the map."""
    return compose(localised, inverse(odom_then))


# ------------------------------------------------------------------------------------------
# Motors
# ------------------------------------------------------------------------------------------
def limit_command(v: float, w: float, max_speed: float, max_rotation: float
                  ) -> tuple[float, float]:
    """(V, W) within the robot's limits; NaN or inf → a stop."""
    if not (math.isfinite(v) and math.isfinite(w)):
        return 0.0, 0.0
    return (max(-max_speed, min(max_speed, v)), max(-max_rotation, min(max_rotation, w)))


# ------------------------------------------------------------------------------------------
# Map
# ------------------------------------------------------------------------------------------
def grid_to_stack(*, name: str, version: int, resolution: float, width: int, height: int,
                  origin: tuple[float, float, float], data: Sequence[int] | np.ndarray
                  ) -> OccupancyGrid:
    """``nav_msgs/OccupancyGrid`` (row-major from the origin cell, −1 unknown, 0–100) as the
    stack's grid (0 free, 1 occupied, 2 unknown; row 0 at the origin as well)."""
    if not (math.isfinite(resolution) and resolution > 0.0):
        raise BadInput(f"map resolution must be > 0 m, got {resolution:g}")
    if width < 1 or height < 1:
        raise BadInput(f"map of {width}×{height} cells")
    if len(data) != width * height:
        raise BadInput(f"map data has {len(data)} cells, width × height is "
                       f"{width}×{height} = {width * height}")
    _finite("map origin", origin)
    if abs(wrap(origin[2])) > 1e-6:
        raise BadInput(f"map origin rotated by {origin[2]:.3f} rad: only unrotated maps")
    values = np.asarray(data, dtype=np.int16)
    if values.size and (values.min() < -1 or values.max() > 100):
        raise BadInput("map cells must be -1 (unknown) or 0-100")
    cells = np.full(values.shape, FREE, dtype=np.uint8)
    cells[values >= OCCUPIED_THRESHOLD] = OCCUPIED
    cells[values < 0] = UNKNOWN
    return OccupancyGrid(name=name, version=version, resolution=resolution, width=width,
                         height=height, cells=cells.tobytes(), origin_x=origin[0],
                         origin_y=origin[1])


def stack_to_grid_data(grid: OccupancyGrid) -> np.ndarray:
    """The stack's grid as ROS occupancy values (int8: 0 free, 100 occupied, −1 unknown)."""
    cells = grid.cells_array().reshape(-1)
    data = np.zeros(cells.shape, dtype=np.int8)
    data[cells == OCCUPIED] = 100
    data[cells == UNKNOWN] = -1
    return data


# ------------------------------------------------------------------------------------------
# Goals
# ------------------------------------------------------------------------------------------
def goal_from_pose(frame: str, x: float, y: float, frames: Sequence[str]) -> tuple[float, float]:
    """A ``geometry_msgs/PoseStamped`` goal as (x, y) on the map, or :class:`BadInput` for a
    frame other than ``frames`` or a position with NaN/inf."""
    if frame not in frames:
        raise BadInput(f"goal in frame {frame!r}: expected {' or '.join(map(repr, frames))}")
    _finite("goal", [x, y])
    return x, y
