"""Virtual Force Field: repulsion from laser points + attraction along the field gradient.

Robot frame: x ahead, y to the left, angles CCW from ahead. VFF is READY while a laser point
lies in the security rectangle (longer at the front). The robot follows the direction of
the vector sum of the forces through the fuzzy drive controller of Follow-Gradient, slowing
down as the nearest obstacle ahead gets close.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from navigation.detour import detour_heading
from navigation.follow import DriveParams, brake, field_direction, fuzzy_drive, wrap_angle
from navigation.footprint import as_corners, body_gap, extents, outer_radius
from navigation.grid import Origin, inside, world_to_cell


@dataclass(frozen=True)
class SecurityArea:
    front: float  # m ahead of the robot centre
    back: float  # m behind it
    half_width: float  # m to each side

    def __post_init__(self) -> None:
        if min(self.front, self.back, self.half_width) < 0:
            raise ValueError("security rectangle sizes must be >= 0 m")


@dataclass(frozen=True)
class SpeedGuard:
    """How :func:`guarded_speed` keeps the robot off the echoes."""

    radius: float  # m, the robot's real radius (a polygon's half width: its detour corridors)
    margin: float  # m kept between the robot's edge and any echo
    decel: float  # m/s², braking assumed (below the base's own)
    reaction_s: float  # s before braking starts (an iteration plus transport latency)
    footprint: tuple[tuple[float, float], ...] = ()  # the polygon's corners; () = the disc

    def __post_init__(self) -> None:
        if self.radius < 0 or self.margin < 0 or self.decel <= 0 or self.reaction_s < 0:
            raise ValueError("need radius, margin, reaction_s >= 0 and decel > 0")

    @functools.cached_property
    def corners(self) -> np.ndarray:
        return as_corners(self.footprint)


GUARD_SCALES = (1.0, 0.7, 0.45, 0.25, 0.1)  # fractions of V tried, fastest first
GUARD_SAMPLES = 8  # poses checked along the stopping arc


def guarded_speed(points: np.ndarray, v: float, w: float, guard: SpeedGuard) -> float:
    """The largest forward speed ≤ ``v`` (m/s; tried at GUARD_SCALES of it, then 0) whose
    stopping arc — ``v`` for ``reaction_s`` then braking at ``decel``, turning at ``w``
    (rad/s) — keeps the robot centre at least radius + margin from every robot-frame echo
    of ``points`` (m), or, when an echo is already closer than that, no closer than the
    nearest echo is now (sliding along a wall is allowed, approaching it is not). For a
    polygon the test is the body's edge (:func:`navigation.footprint.body_gap`) at each pose
    of the arc, turned with it. A round robot turning in place touches nothing, so V = 0 is
    always safe: VFF may stop, never drive into what it sees (a polygon's corners sweep its
    outer circle as it turns in place). Reversing (v ≤ 0) is not guarded."""
    points = _as_points(points)
    if v <= 0.0 or not len(points):
        return v
    # m per radian turned the body's edge moves (0: a disc's does not)
    sweep = outer_radius(guard.corners, 0.0)
    return _guarded_speed(points, float(v), float(w), guard.corners, float(guard.radius), sweep,
                          float(guard.margin), float(guard.reaction_s), float(guard.decel))


@dataclass(frozen=True)
class VffParams:
    """VFF parameters (the ``vff`` section of params.yaml)."""

    security: SecurityArea
    window: float  # m: farther points do not repel
    repulsion_gain: float  # per degree of scan, force of one point at 1 m (∝ 1/d²)
    vicinity: int  # cells, window of the attraction direction (3 or 5)
    clearance_stop: float  # m: nearest point ahead at which V = v_close
    clearance_slow: float  # m: nearest point ahead from which V is not reduced
    v_close: float  # m/s
    memory_s: float  # s: echoes that left the laser's view still count this long
    memory_cell: float  # m: grid of the echo memory (one remembered echo per cell)
    hold_s: float  # s: READY for this long after the rectangle was last invaded
    way_half_width: float  # m: half-width of the way along the attraction (see steer)
    guard: SpeedGuard
    drive: DriveParams
    front_min: float = 0.0  # m ahead of the robot centre at standstill (0: always the full
    #                         security.front); the front grows with the stopping distance
    contact: SecurityArea | None = None  # echoes the field explains invade only this
    ignore_mapped: bool = False  # True: echoes on impassable field cells (the map's
    #                              obstacles, which the field already avoids) invade only the
    #                              contact rectangle
    detour: bool = False  # True: a blocked way is left by the nearest free corridor
    #                       (navigation.detour) rather than by the repulsion's push
    lookahead_m: float = 0.0  # m: the attraction aims down the field this far (0: vicinity)
    lookahead_s: float = 0.0  # s: plus this long at the current speed
    contact_guard: SpeedGuard | None = None  # the stopping arc at the present speed and turn
    #                                          coming this close to any echo makes VFF READY
    arc_guard: bool = False  # the stopping arc check (contact_guard) is on
    mapped_reach: float = math.inf  # m: how far ahead the map's obstacles close a detour
    #                                 corridor (unexpected ones: window); the field keeps
    #                                 the robot off walls, a detour only must not hit them soon
    way_reach: float = 0.0  # m beyond the security front: an unexpected echo on the way this
    #                         far makes VFF READY, so the detour starts early enough

    def __post_init__(self) -> None:
        if self.window <= 0 or self.repulsion_gain < 0:
            raise ValueError("window must be > 0 m and repulsion_gain >= 0")
        if self.vicinity not in (3, 5):
            raise ValueError("vicinity must be 3 or 5")
        if not 0 <= self.clearance_stop < self.clearance_slow:
            raise ValueError("need 0 <= clearance_stop < clearance_slow")
        if self.way_half_width <= 0:
            raise ValueError("way_half_width must be > 0 m")
        if self.memory_s < 0 or self.memory_cell <= 0 or self.hold_s < 0:
            raise ValueError("need memory_s >= 0 s, memory_cell > 0 m and hold_s >= 0 s")

    @classmethod
    def from_params(cls, mapping: Mapping[str, Any]) -> VffParams:
        security = SecurityArea(front=mapping["security_front"], back=mapping["security_back"],
                                half_width=mapping["security_half_width"])
        rest = {k: mapping[k] for k in ("window", "repulsion_gain", "vicinity",
                                        "clearance_stop", "clearance_slow", "v_close",
                                        "memory_s", "memory_cell", "hold_s",
                                        "way_half_width")}
        footprint = tuple(map(tuple, mapping.get("robot_footprint", ())))
        guard = SpeedGuard(radius=mapping["robot_radius"], margin=mapping["guard_margin"],
                           decel=mapping["guard_decel"], reaction_s=mapping["guard_reaction_s"],
                           footprint=footprint)
        contact, contact_guard = None, None
        if "contact_margin" in mapping:
            margin = mapping["contact_margin"]
            front, back, side = extents(guard.corners, mapping["robot_radius"])
            contact = SecurityArea(front=front + margin, back=back + margin,
                                   half_width=side + margin)
            contact_guard = SpeedGuard(radius=mapping["robot_radius"],
                                       margin=float(mapping.get("arc_margin", 0.0)),
                                       decel=mapping["guard_decel"],
                                       reaction_s=mapping["guard_reaction_s"],
                                       footprint=footprint)
        return cls(security=security, guard=guard, drive=DriveParams.from_params(mapping),
                   front_min=float(mapping.get("security_front_min", 0.0)), contact=contact,
                   ignore_mapped=bool(mapping.get("ignore_mapped", False)),
                   detour=bool(mapping.get("detour", False)),
                   lookahead_m=float(mapping.get("lookahead_m", 0.0)),
                   lookahead_s=float(mapping.get("lookahead_s", 0.0)),
                   mapped_reach=float(mapping.get("mapped_reach", math.inf)),
                   contact_guard=contact_guard,
                   arc_guard=bool(mapping.get("arc_guard", False)),
                   way_reach=float(mapping.get("way_reach", 0.0)), **rest)


def security_at(params: VffParams, v: float) -> SecurityArea:
    """The security rectangle at forward speed ``v`` (m/s): its front reaches ``front_min``
    plus what the robot travels before it stands still (a reaction time at ``v``, then
    braking at the guard's deceleration), at most ``security.front``. A slow robot in
    clutter does not see the pillars ahead of it as a threat; a fast one sees far enough to
    stop."""
    area = params.security
    if params.front_min <= 0.0:
        return area
    v = max(0.0, v)
    reach = params.front_min + v * params.guard.reaction_s + v * v / (2.0 * params.guard.decel)
    return SecurityArea(front=min(area.front, reach), back=area.back,
                        half_width=area.half_width)


@dataclass(frozen=True)
class VffCommand:
    v: float  # m/s
    w: float  # rad/s
    ready: bool  # a laser point is inside the security rectangle
    direction: float | None  # rad, world frame, direction of the resultant (None: no force)
    angle_error: float  # rad, direction − heading
    clearance: float  # m, nearest laser point in the corridor ahead (inf: none)
    side: int = 0  # detour side (+1 left, -1 right of the attraction; 0: none)


@functools.lru_cache(maxsize=8)
def beam_directions(angle_min: float, angle_increment: float, count: int) -> np.ndarray:
    """(count, 2) unit vectors (cos, sin) of a scan's beams, robot frame, read-only: the same
    for every scan of a laser, so computed once (this runs on the motor path)."""
    angles = angle_min + angle_increment * np.arange(count)
    directions = np.column_stack((np.cos(angles), np.sin(angles)))
    directions.flags.writeable = False
    return directions


def laser_points(ranges: np.ndarray, angle_min: float, angle_increment: float,
                 range_max: float) -> np.ndarray:
    """(N, 2) robot-frame points (m) of the echoes; ranges ≥ range_max (no echo), ≤ 0 or
    non-finite are dropped (NaN fails both comparisons)."""
    ranges = np.array(ranges, np.float64).ravel()  # a writable copy: one compiled kernel
    directions = beam_directions(float(angle_min), float(angle_increment), ranges.size)
    return _echo_points(ranges, directions, float(range_max))


def in_security_area(points: np.ndarray, area: SecurityArea) -> bool:
    """True when any robot-frame point lies in the rectangle −back ≤ x ≤ front, |y| ≤ half."""
    return _in_rectangle(_as_points(points), float(area.front), float(area.back),
                         float(area.half_width))


def vff_resultant(points: np.ndarray, attraction: float | None, angle_increment: float,
                  params: VffParams, weights: np.ndarray | None = None) -> np.ndarray:
    """Force vector (robot frame): a unit attraction towards ``attraction`` (rad, robot frame;
    None = none) plus the sum of the points' repulsions: −p̂ · gain / d² for each point closer
    than ``window`` (none beyond), the gain scaled by the scan's angular step so it does not
    depend on the laser, and by the point's weight (default 1: one beam)."""
    points = _as_points(points)
    weights = (np.ones(len(points)) if weights is None
               else np.ascontiguousarray(weights, np.float64).ravel())
    gain = params.repulsion_gain * math.degrees(abs(angle_increment))
    force = _repulsion_sum(points, weights, float(params.window), float(gain))
    if attraction is not None:
        force += (math.cos(attraction), math.sin(attraction))
    return force


CONTACT_HAIR = 0.03  # m beyond the body: a gap the robot squeezes through rather than round
HEAD_ON = 0.3  # |lateral| / |opposing| repulsion below which an obstacle is straight ahead
TURNED = 0.25  # fraction of the opposing repulsion turned sideways


def path_blocked(points: np.ndarray, attraction: float, half_width: float,
                 reach: float) -> bool:
    """True when a robot-frame point (m) lies on the way along ``attraction`` (rad, robot
    frame): 0 < along ≤ ``reach`` m and |across| ≤ ``half_width`` m."""
    return _on_way(_as_points(points), math.cos(attraction), math.sin(attraction),
                   float(reach), float(half_width))


def steer(attraction: float | None, repulsion: np.ndarray, points: np.ndarray,
          half_width: float, reach: float, side: int = 0) -> tuple[np.ndarray, int]:
    """(direction vector, side): the vector sum of the unit attraction towards
    ``attraction`` (rad, robot frame; None = none) and the ``repulsion``, except that
    repulsion against the attraction does not push the robot back: only its part across the
    attraction steers. When the way along the attraction is blocked (an echo within
    ``half_width`` m of that line, up to ``reach`` m: :func:`path_blocked`) TURNED of the
    opposing part is added, turned to that same side, so the robot slides round the
    obstacle; when the way is free (a door or a passage the robot is aimed at) the walls
    beside it only centre the robot, since turning away from the opening would be wrong
    (slowing down is the clearance's business). Plain VFF stops and spins in front of an
    obstacle, or between two, where the forces cancel or point back; this way the robot
    always advances within 90° of the attraction. Nearly head-on (|across| < HEAD_ON ·
    |opposing|) and blocked, the detour side is ``side`` (+1 left, −1 right of the
    attraction) when given, so it does not flip while going round, else the one with the
    farther echoes; the side used is returned (0: no detour)."""
    if attraction is None:
        return repulsion, 0
    a = np.array([math.cos(attraction), math.sin(attraction)])
    left = np.array([-a[1], a[0]])
    along = float(repulsion @ a)
    if along >= 0.0:
        return a + repulsion, 0
    across = float(repulsion @ left)
    if not path_blocked(points, attraction, half_width, reach):
        return a + across * left, 0
    if abs(across) >= HEAD_ON * -along:
        return a + (across + math.copysign(TURNED * -along, across)) * left, 0
    if side == 0:
        points = np.asarray(points, np.float64).reshape(-1, 2)
        lateral = points @ left
        free = [float(np.hypot(*points[mask].T).mean()) if mask.any() else math.inf
                for mask in (lateral > 0, lateral < 0)]
        side = 1 if free[0] >= free[1] else -1
    return a + side * (HEAD_ON + TURNED) * -along * left, side


def clearance_ahead(points: np.ndarray, half_width: float) -> float:
    """Distance (m) of the nearest point ahead (x > 0) within ±half_width; inf if none."""
    return _clearance(_as_points(points), float(half_width))


def vff_command(ranges: np.ndarray, angle_min: float, angle_increment: float,
                range_max: float, field: np.ndarray, resolution: float, origin: Origin,
                pose: tuple[float, float, float], v: float, w: float,
                params: VffParams,
                remembered: tuple[np.ndarray, np.ndarray] | None = None,
                side: int = 0, points: np.ndarray | None = None,
                unexpected: np.ndarray | None = None) -> VffCommand:
    """One VFF iteration from a laser scan (robot frame), the distance field and the pose
    (x m, y m, theta rad), with current speeds v (m/s), w (rad/s). ``remembered``: echoes
    out of the laser's view (robot-frame points, weights; :mod:`navigation.echo_memory`),
    which count for the rectangle and repel like the scan's. ``side``: the detour side kept
    from the previous iteration (:func:`steer`). ``points``: :func:`laser_points` of the
    scan when the caller already has them. ``unexpected``: bool mask over the scan's points
    then the remembered ones (:func:`navigation.echo_filter.unexplained`): only those block
    the way (the map's obstacles are the field's business); None: every echo."""
    x, y, theta = pose
    if points is None:
        points = laser_points(ranges, angle_min, angle_increment, range_max)
    weights = np.ones(len(points))
    if remembered is not None and len(remembered[0]):
        points = np.vstack((points, remembered[0]))
        weights = np.concatenate((weights, remembered[1]))
    ready = in_security_area(points, params.security)
    row, col = world_to_cell(x, y, resolution, origin)
    found = field_direction(field, resolution, origin, x, y, v, params.vicinity,
                            params.lookahead_m, params.lookahead_s)
    attraction = None if found is None else wrap_angle(found[0] - theta)
    repulsion = vff_resultant(points, None, angle_increment, params, weights)
    blocking = points if unexpected is None else points[np.asarray(unexpected, bool)]
    force = None
    if params.detour and attraction is not None and path_blocked(
            blocking, attraction, params.way_half_width, params.window):
        reach = np.full(len(points), params.window)
        if unexpected is not None:
            reach[~np.asarray(unexpected, bool)] = min(params.mapped_reach, params.window)
        heading, side = detour_heading(points, attraction, params.way_half_width,
                                       params.guard.radius + CONTACT_HAIR, reach, side)
        if heading is not None:
            force = np.array([math.cos(heading), math.sin(heading)])
    if force is None:  # free way, or no corridor at all: the walls centre (the guard slows)
        force, side = steer(attraction, repulsion, blocking, params.way_half_width,
                            params.window, 0 if params.detour else side)
    clear = clearance_ahead(points, params.security.half_width)
    here = float(field[row, col]) if inside(field.shape, row, col) else math.inf
    distance = here if math.isfinite(here) else (found[1] if found else 0.0)
    if math.hypot(*force) < 1e-9:
        cmd_v, cmd_w = brake()
        return VffCommand(cmd_v, cmd_w, ready, None, 0.0, clear)
    error = math.atan2(force[1], force[0])
    cmd_v, cmd_w = fuzzy_drive(error, distance, v, w, params.drive, clearance=clear,
                               clearance_stop=params.clearance_stop,
                               clearance_slow=params.clearance_slow, v_close=params.v_close)
    cmd_v = guarded_speed(points, cmd_v, cmd_w, params.guard)
    return VffCommand(cmd_v, cmd_w, ready, wrap_angle(theta + error), error, clear, side)


def _as_points(points: np.ndarray) -> np.ndarray:
    """``points`` as the (N, 2) C-ordered float64 array the kernels below are compiled for
    (the same array when it already is one)."""
    return np.ascontiguousarray(points, np.float64).reshape(-1, 2)


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels now, not in the first iteration."""
    points = laser_points(np.array([1.0, 9.0], np.float32), 0.0, 0.1, 8.0)
    in_security_area(points, SecurityArea(1.0, 0.0, 0.5))
    _repulsion_sum(points, np.ones(len(points)), 1.5, 1.0)
    path_blocked(points, 0.0, 0.5, 1.0)
    guarded_speed(points, 0.5, 0.1, SpeedGuard(0.2, 0.05, 2.0, 0.2))
    clearance_ahead(points, 0.5)


# The kernels of the per-scan work on the motor path, each one pass over the points. Written
# as loops, not numpy expressions: on these machines an iteration starts with cold caches
# (its thread slept since the last scan), and a dozen numpy calls per function cost several
# times a compiled loop's few hundred instructions.

@numba.njit(cache=True)
def _echo_points(ranges, directions, range_max):
    count = 0
    for r in ranges:
        if 0.0 < r < range_max:
            count += 1
    points = np.empty((count, 2))
    k = 0
    for i, r in enumerate(ranges):
        if 0.0 < r < range_max:
            points[k, 0] = r * directions[i, 0]
            points[k, 1] = r * directions[i, 1]
            k += 1
    return points


@numba.njit(cache=True)
def _guarded_speed(points, v, w, corners, radius, sweep, margin, reaction_s, decel):
    now = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        now[i] = body_gap(points[i, 0], points[i, 1], corners, radius)
    keep = min(margin, now.min()) - 1e-3
    for scale in GUARD_SCALES:
        u = v * scale
        travel = u * reaction_s + u * u / (2.0 * decel)  # m until standstill
        curvature = w / u
        reach = travel * (1.0 + sweep * abs(curvature))
        closest = math.inf
        for i in range(points.shape[0]):
            if not now[i] < keep + reach + 1e-3:
                continue
            for k in range(1, GUARD_SAMPLES + 1):  # poses along the stopping arc
                d = travel * k / GUARD_SAMPLES
                if abs(curvature) < 1e-6:
                    x, y, heading = d, 0.0, 0.0
                else:
                    heading = curvature * d
                    x, y = math.sin(heading) / curvature, (1.0 - math.cos(heading)) / curvature
                dx, dy = points[i, 0] - x, points[i, 1] - y
                c, s = math.cos(heading), math.sin(heading)
                closest = min(closest, body_gap(c * dx + s * dy, c * dy - s * dx, corners,
                                                radius))
        if closest >= keep:  # inf: no echo near enough to matter
            return u
    return 0.0


@numba.njit(cache=True)
def _in_rectangle(points, front, back, half_width):
    for i in range(points.shape[0]):
        if -back <= points[i, 0] <= front and abs(points[i, 1]) <= half_width:
            return True
    return False


@numba.njit(cache=True)
def _repulsion_sum(points, weights, window, gain):
    # Summed in point order, as numpy sums the rows of the (N, 2) forces.
    force = np.zeros(2)
    for i in range(points.shape[0]):
        d = math.hypot(points[i, 0], points[i, 1])
        if 1e-6 < d < window:
            scale = d ** 3.0
            force[0] += -gain * weights[i] * points[i, 0] / scale  # p̂ / d²
            force[1] += -gain * weights[i] * points[i, 1] / scale
    return force


@numba.njit(cache=True)
def _on_way(points, c, s, reach, half_width):
    for i in range(points.shape[0]):
        along = points[i, 0] * c + points[i, 1] * s
        across = points[i, 1] * c - points[i, 0] * s
        if 0.0 < along <= reach and abs(across) <= half_width:
            return True
    return False


@numba.njit(cache=True)
def _clearance(points, half_width):
    nearest = math.inf
    for i in range(points.shape[0]):
        if points[i, 0] > 0.0 and abs(points[i, 1]) <= half_width:
            nearest = min(nearest, math.hypot(points[i, 0], points[i, 1]))
    return nearest
