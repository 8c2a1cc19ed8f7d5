"""Giving way to what moves: is a tracked mover on a collision course with the robot, and
which motion keeps clear of it over the next seconds while still making progress.

A mover is predicted at constant velocity until the field says a wall is there, where it turns
back (a person pacing, at a dead end: he does not go through the wall), its radius growing by
``spread`` m per second of prediction (it may turn or change pace) and by ``turn_spread`` m
per second once it is at the wall (where it goes next is anybody's guess), by at most
``max_spread`` in all, and by ``fast_margin_s`` × its speed beyond ``walking_speed`` (a fast
mover is tracked later and closes a gap sooner); and by ``along_spread`` m per second (at most
``max_along_spread``)
along its line of travel only: the mover is then a capsule, somewhere on that line near its
predicted point, for a walker may stop, speed up or turn round (and its tracked velocity lags
a turn by half a second), while the room beside it stays as it is. The robot's own
course, for the threat, is the way the field takes it (:func:`navigation.lookahead.walk_path`)
at its current speed (at least ``min_speed``: a robot that stands still in a mover's path is
still in it).

The motion is chosen among sampled commands (V, W) held for a while then braked to a stop,
each simulated with the base's accelerations and then left standing for ``standstill_s``:
those that keep ``keep_margin`` from every mover over all that time, ``static_margin`` from
every other echo and stay on the field compete on progress down the field. Where the robot
ends up counts as much as how it gets there: standing in an oncoming person's way is not
safe, so the robot steps aside in time rather than slowing down until it is too late. When
no sample is safe, the walls come first (never drive into one to flee), then the one that
comes least close to a mover wins (step aside, back off): in one score, progress minus
``violation_weight`` per metre the margin is not kept, so the choice does not flip between
two equally bad ways.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from scipy import ndimage

from navigation.grid import Origin


@dataclass(frozen=True)
class Mover:
    x: float  # m, world
    y: float
    vx: float  # m/s
    vy: float
    radius: float  # m


@dataclass(frozen=True)
class GiveWayParams:
    radius: float  # m, the robot's
    horizon_s: float = 3.0  # s predicted
    step_s: float = 0.2  # s between predicted poses
    threat_margin: float = 0.4  # m between the bodies under which a course is a threat
    keep_margin: float = 0.15  # m between the bodies the chosen motion keeps from movers
    static_margin: float = 0.1  # m from the body to any other echo
    min_speed: float = 0.5  # m/s: the robot's course is predicted at least this fast
    v_max: float = 1.2  # m/s, forward samples up to this
    v_back: float = 0.3  # m/s backwards at most
    w_max: float = 1.5  # rad/s
    accel: float = 1.5  # m/s², the base's
    brake: float = 2.5  # m/s²
    angular_accel: float = 6.0  # rad/s²
    clearance_weight: float = 0.1  # progress (m) a metre of extra clearance is worth
    stick: float = 0.15  # progress (m) keeping the previous choice is worth
    violation_weight: float = 100.0  # progress (m) lost per metre the keep margin is not kept
    spread: float = 0.05  # m/s: a mover's predicted radius grows this fast (it may turn)
    turn_spread: float = 0.5  # m/s: and this much faster once it has reached a wall
    max_spread: float = 0.15  # m: the growth is at most this (one step or two of a person)
    along_spread: float = 0.0  # m/s: and this fast along its line of travel (it may stop,
    #                            speed up or turn round; the tracker lags a turn)
    max_along_spread: float = 0.0  # m: that growth is at most this
    standstill_s: float = 3.0  # s the robot is then predicted standing where it stopped
    latency_s: float = 0.0  # s before a command chosen now is at the base (an iteration and
    #                         the transport): the present motion goes on until then
    fast_v_max: float = 1.2  # m/s, forward samples up to this with a mover faster than a walker
    walking_speed: float = 1.0  # m/s: a mover faster than this is kept farther from, by
    fast_margin_s: float = 0.0  # s × its speed beyond walking_speed, in every gap to it (at
    #                             2 m/s a metre lost to a late track is half a second)

    def __post_init__(self) -> None:
        if min(self.radius, self.horizon_s, self.step_s, self.v_max, self.fast_v_max, self.w_max,
               self.accel,
               self.brake, self.angular_accel) <= 0:
            raise ValueError("give-way sizes, times, speeds and accelerations must be > 0")
        if min(self.threat_margin, self.keep_margin, self.static_margin, self.min_speed,
               self.v_back, self.clearance_weight, self.latency_s, self.along_spread,
               self.max_along_spread, self.walking_speed, self.fast_margin_s) < 0:
            raise ValueError("give-way margins and weights must be >= 0")

    @property
    def motion_times(self) -> np.ndarray:
        """s from now of the predicted poses while a command holds."""
        return np.arange(1, int(round(self.horizon_s / self.step_s)) + 1) * self.step_s

    @property
    def times(self) -> np.ndarray:
        """s from now of every predicted pose: the motion, then standing still."""
        total = self.horizon_s + self.standstill_s
        return np.arange(1, int(round(total / self.step_s)) + 1) * self.step_s


def predict(movers: list[Mover], times: np.ndarray, field: np.ndarray | None = None,
            resolution: float = 1.0, origin: Origin = (0.0, 0.0)) -> np.ndarray:
    """(M, T, 2) positions of the movers at ``times`` (s from now), at constant velocity; with
    a ``field``, a mover that reaches its impassable cells (walls) from a passable one turns
    back there (:func:`stopped_at` says when)."""
    return _predict(movers, times, field, resolution, origin)[0]


def stopped_at(movers: list[Mover], times: np.ndarray, field: np.ndarray | None = None,
               resolution: float = 1.0, origin: Origin = (0.0, 0.0)) -> np.ndarray:
    """(M,) the time (s from now) each mover's prediction reaches a wall (inf: never)."""
    return _predict(movers, times, field, resolution, origin)[1]


def spread_radius(movers: list[Mover], times: np.ndarray, stops: np.ndarray,
                  params: GiveWayParams) -> np.ndarray:
    """(M, T) m each mover's predicted body is grown by (its uncertainty)."""
    after = np.maximum(times[None, :] - stops[:, None], 0.0)
    return np.minimum(params.spread * times[None, :] + params.turn_spread * after,
                      params.max_spread)


def body_gaps(points: np.ndarray, movers: list[Mover], future: np.ndarray,
              times: np.ndarray, stops: np.ndarray, params: GiveWayParams) -> np.ndarray:
    """(..., M, T) m between the robot's body at ``points`` (..., T, 2) and each mover's
    predicted body (``future`` (M, T, 2) from :func:`_predict`, grown by its spread and drawn
    out along its line of travel)."""
    heading = np.array([(m.vx, m.vy) for m in movers], np.float64).reshape(-1, 2)
    norm = np.hypot(heading[:, 0], heading[:, 1])
    # (M, 2); 0 when standing, which leaves a standing mover a disc (it slides nowhere)
    unit = heading / np.where(norm > 0.0, norm, 1.0)[:, None]
    offset = points[..., None, :, :] - future  # (..., M, T, 2)
    along = offset[..., 0] * unit[:, None, 0] + offset[..., 1] * unit[:, None, 1]
    reach = np.minimum(params.along_spread * times, params.max_along_spread)  # (T,)
    slide = np.clip(along, -reach, reach)
    gaps = np.hypot(offset[..., 0] - slide * unit[:, None, 0],
                    offset[..., 1] - slide * unit[:, None, 1])
    gaps -= (params.radius + np.array([m.radius for m in movers])
             + fast_margin(movers, params))[:, None]
    return gaps - spread_radius(movers, times, stops, params)


def fast_margin(movers: list[Mover], params: GiveWayParams) -> np.ndarray:
    """(M,) m more room kept from each mover for its speed beyond a walker's."""
    speed = np.array([math.hypot(m.vx, m.vy) for m in movers], np.float64)
    return params.fast_margin_s * np.maximum(speed - params.walking_speed, 0.0)


def least_body_gaps(paths: np.ndarray, movers: list[Mover], future: np.ndarray,
                    times: np.ndarray, stops: np.ndarray, params: GiveWayParams) -> np.ndarray:
    """(K,) the least of :func:`body_gaps` over the movers and times for each path of
    ``paths`` (K, T, 2), as one compiled loop: with 20 movers and 300 sampled motions the
    numpy expression built (K, M, T) arrays several times over at every iteration, most of
    Give-Way's time."""
    heading = np.array([(m.vx, m.vy) for m in movers], np.float64).reshape(-1, 2)
    norm = np.hypot(heading[:, 0], heading[:, 1])
    unit = heading / np.where(norm > 0.0, norm, 1.0)[:, None]
    reach = np.minimum(params.along_spread * times, params.max_along_spread)
    grown = (params.radius + (np.array([m.radius for m in movers])
                              + fast_margin(movers, params))[:, None]
             + spread_radius(movers, times, stops, params))  # (M, T)
    return _least_gaps(np.ascontiguousarray(paths, np.float64), unit,
                       np.ascontiguousarray(future, np.float64),
                       np.ascontiguousarray(reach, np.float64), grown)


@numba.njit(cache=True)
def _least_gaps(paths, unit, future, reach, grown):
    k_count, t_count = paths.shape[0], paths.shape[1]
    out = np.full(k_count, np.inf)
    for k in range(k_count):
        least = np.inf
        for m in range(future.shape[0]):
            ux, uy = unit[m, 0], unit[m, 1]
            for t in range(t_count):
                dx = paths[k, t, 0] - future[m, t, 0]
                dy = paths[k, t, 1] - future[m, t, 1]
                slide = min(max(dx * ux + dy * uy, -reach[t]), reach[t])
                gap = math.hypot(dx - slide * ux, dy - slide * uy) - grown[m, t]
                if gap < least:
                    least = gap
        out[k] = least
    return out


def warm_up() -> None:
    """Compile (or load from numba's cache) the gaps' kernel now, not in the first
    iteration."""
    _least_gaps(np.zeros((1, 2, 2)), np.zeros((1, 2)), np.zeros((1, 2, 2)), np.zeros(2),
                np.zeros((1, 2)))


def _predict(movers: list[Mover], times: np.ndarray, field: np.ndarray | None,
             resolution: float, origin: Origin) -> tuple[np.ndarray, np.ndarray]:
    stops = np.full(len(movers), np.inf)
    if not movers:
        return np.zeros((0, len(times), 2)), stops
    start = np.array([(m.x, m.y) for m in movers])
    velocity = np.array([(m.vx, m.vy) for m in movers])
    positions = start[:, None, :] + velocity[:, None, :] * times[None, :, None]
    if field is None:
        return positions, stops
    h, w = field.shape
    cols = np.floor((positions[..., 0] - origin[0]) / resolution).astype(np.int64)
    rows = np.floor((positions[..., 1] - origin[1]) / resolution).astype(np.int64)
    inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    free = np.zeros(positions.shape[:2], bool)
    free[inside] = np.isfinite(field[rows[inside], cols[inside]])
    for i in range(len(movers)):
        blocked = np.flatnonzero(~free[i])
        if not len(blocked) or blocked[0] == 0:
            continue  # clear all along, or starting by a wall (walking along it)
        # At the wall it turns back (a person pacing, or at a dead end), walking back over
        # where it came from (which is free), no farther than where it started.
        k = blocked[0] - 1
        back = positions[i, k] - velocity[i] * (times[k:] - times[k])[:, None]
        gone = np.hypot(*(back - positions[i, k]).T) > np.hypot(*(start[i] - positions[i, k]))
        back[gone] = start[i]
        positions[i, k:] = back
        stops[i] = times[k]
    return positions, stops


def along(path: np.ndarray, distances: np.ndarray) -> np.ndarray:
    """(T, 2) points at ``distances`` (m) along the polyline ``path`` (N, 2); past its end,
    its end."""
    path = np.asarray(path, np.float64).reshape(-1, 2)
    if len(path) == 1:
        return np.repeat(path, len(distances), axis=0)
    cumulative = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    return np.column_stack([np.interp(distances, cumulative, path[:, 0]),
                            np.interp(distances, cumulative, path[:, 1])])


def threat(course: np.ndarray, speed: float, movers: list[Mover], params: GiveWayParams,
           walls: tuple = ()) -> float:
    """How close (m between the bodies) the nearest mover comes to the robot driven along
    ``course`` (the field's way, world (N, 2) from the robot) at ``speed`` m/s (at least
    ``min_speed``) over the horizon, counting only a mover that approaches (the distance
    shrinks from now); inf when none. ``walls``: (field, resolution, origin) to stop the
    movers' predictions at."""
    if not movers:
        return math.inf
    times = np.concatenate([[0.0], params.motion_times])
    robot = along(course, max(speed, params.min_speed) * times)
    worst = math.inf
    future, stops = _predict(movers, times, *(walls or (None, 1.0, (0.0, 0.0))))
    for gaps in body_gaps(robot, movers, future, times, stops, params):
        nearest = int(np.argmin(gaps))
        if nearest == 0 and gaps[1] >= gaps[0]:
            continue  # going apart: it will not come closer than it is now
        worst = min(worst, float(gaps[nearest]))
    return worst


HEADINGS = np.radians([-150.0, -120.0, -90.0, -60.0, -40.0, -25.0, -12.0, 0.0, 12.0, 25.0,
                       40.0, 60.0, 90.0, 120.0, 150.0, 180.0])
"""Headings tried, relative to the field's direction at the robot: a lane to either side, or
back the way it came (retreating, turned round, is faster than backing up)."""
HEADING_GAIN = 2.5  # rad/s per rad: how the sampled motions turn to their heading


def candidates(params: GiveWayParams, fast: bool = False) -> np.ndarray:
    """(K, 4) sampled motions: V m/s (up to ``v_max``, or ``fast_v_max`` when ``fast``: a
    mover faster than a walker is got out of the way of at the robot's pace), heading rad
    (relative to the field's direction; for backing off, to the robot's heading), held for s,
    after waiting (standing, turning to the heading) for s; then a stop."""
    top = params.fast_v_max if fast else params.v_max
    speeds = [0.2 + (top - 0.2) * f for f in (0.0, 0.25, 0.5, 0.75, 1.0)]
    rows = [(0.0, 0.0, params.horizon_s, 0.0)]  # standing still
    for v in speeds:
        for heading in HEADINGS:
            for hold in (1.0, params.horizon_s):
                for wait in (0.0, 1.0):
                    rows.append((v, heading, hold, wait))
    if params.v_back > 0:  # backing off straight, as it stands (it sees nothing behind)
        rows += [(-params.v_back, 0.0, hold, 0.0) for hold in (1.0, params.horizon_s)]
    return np.array(rows)


def simulate(pose: tuple[float, float, float], v: float, w: float, commands: np.ndarray,
             params: GiveWayParams, reference: float = 0.0) -> np.ndarray:
    """(K, T, 2) positions of the robot under each sampled motion from ``pose`` and speeds
    (v, w), ``reference`` (rad, world) the field's direction the headings are relative to,
    with the base's accelerations (vectorised over the motions)."""
    x = np.full(len(commands), pose[0])
    y = np.full(len(commands), pose[1])
    theta = np.full(len(commands), pose[2])
    speed = np.full(len(commands), float(v))
    turn = np.full(len(commands), float(w))
    heading = headings(commands, pose[2], reference)
    dt = params.step_s
    out = np.empty((len(commands), len(params.times), 2))
    for k, t in enumerate(params.times):
        if t - dt < params.latency_s - 1e-9:  # not at the base yet: the present motion
            target_v, target_w = np.full_like(speed, v), np.full_like(turn, w)
        else:
            target_v, target_w = targets(commands, t - dt, theta, heading, params)
        rising = (target_v * speed >= 0) & (np.abs(target_v) > np.abs(speed))
        dv = np.where(rising, params.accel, params.brake) * dt
        speed = speed + np.clip(target_v - speed, -dv, dv)
        turn = turn + np.clip(target_w - turn, -params.angular_accel * dt,
                              params.angular_accel * dt)
        theta = theta + turn * dt
        x = x + speed * np.cos(theta) * dt
        y = y + speed * np.sin(theta) * dt
        out[:, k, 0], out[:, k, 1] = x, y
    return out


def headings(commands: np.ndarray, theta: float, reference: float) -> np.ndarray:
    """(K,) world headings the sampled motions turn to: the field's direction plus their
    offset; backing off keeps the robot's own."""
    return np.where(commands[:, 0] < 0.0, theta, reference + commands[:, 1])


def targets(commands: np.ndarray, t: float, theta: np.ndarray | float, heading: np.ndarray,
            params: GiveWayParams) -> tuple[np.ndarray, np.ndarray]:
    """(V, W) each sampled motion asks for at time ``t`` (s from now), the robot heading
    ``theta``: standing while it waits, then V towards its heading; a stop after."""
    wait, hold = commands[:, 3], np.minimum(commands[:, 2], params.horizon_s)
    moving = (t >= wait - 1e-9) & (t < wait + hold - 1e-9)
    error = np.arctan2(np.sin(heading - theta), np.cos(heading - theta))
    steer = np.clip(HEADING_GAIN * error, -params.w_max, params.w_max)
    turning = t < wait + hold - 1e-9
    return np.where(moving, commands[:, 0], 0.0), np.where(turning, steer, 0.0)


ECHO_CELL = 0.04  # m: the echoes' distance map is this fine (the gap is known to ±3 cm)


def echo_gap(paths: np.ndarray, echoes: np.ndarray) -> np.ndarray:
    """(K,) the least distance (m) from each path's (K, T, 2) poses to any echo (N, 2), from
    a distance transform of the echoes on a grid round the paths (inf: no echo)."""
    if not len(echoes):
        return np.full(len(paths), math.inf)
    flat = paths.reshape(-1, 2)
    low = flat.min(axis=0) - 1.0
    high = flat.max(axis=0) + 1.0
    near = echoes[np.all((echoes >= low) & (echoes <= high), axis=1)]
    if not len(near):
        return np.full(len(paths), 1.0)  # every echo farther than a metre from every pose
    shape = np.ceil((high - low) / ECHO_CELL).astype(int) + 1
    grid = np.ones((shape[1], shape[0]), bool)
    cells = np.floor((near - low) / ECHO_CELL).astype(int)
    grid[cells[:, 1], cells[:, 0]] = False
    distance = ndimage.distance_transform_edt(grid) * ECHO_CELL
    at = np.floor((flat - low) / ECHO_CELL).astype(int)
    gaps = distance[at[:, 1], at[:, 0]] - 0.5 * ECHO_CELL
    return np.minimum(gaps.reshape(paths.shape[:2]).min(axis=1), 1.0)


@dataclass(frozen=True)
class Choice:
    v: float  # m/s, the command now
    w: float  # rad/s
    safe: bool  # the motion keeps every margin
    motion: tuple[float, float, float, float]  # the sampled motion (see candidates)


def choose(pose: tuple[float, float, float], v: float, w: float, movers: list[Mover],
           echoes: np.ndarray, field: np.ndarray, resolution: float, origin: Origin,
           params: GiveWayParams, reference: float | None = None,
           previous: tuple[float, float, float, float] | None = None) -> Choice:
    """The sampled motion that keeps clear of ``movers`` and of the world-frame ``echoes``
    (N, 2: the static ones) with the most progress down ``field``, ``reference`` (rad, world)
    the field's direction at the robot (None: its heading); the ``previous`` choice wins ties
    by ``stick`` m of progress, so the robot does not dither between equal ways. Not safe
    when no sample keeps the margins (the least unsafe one is returned)."""
    commands = candidates(params, fast=any(math.hypot(m.vx, m.vy) > params.walking_speed
                                           for m in movers))
    reference = pose[2] if reference is None else reference
    paths = simulate(pose, v, w, commands, params, reference)  # (K, T, 2)
    future, stops = _predict(movers, params.times, field, resolution, origin)  # (M, T, 2)
    if len(future):
        mover_gap = least_body_gaps(paths, movers, future, params.times, stops, params)
    else:
        mover_gap = np.full(len(commands), math.inf)
    static_gap = echo_gap(paths, np.asarray(echoes, np.float64).reshape(-1, 2)) - params.radius
    cols = np.floor((paths[:, :, 0] - origin[0]) / resolution).astype(np.int64)
    rows = np.floor((paths[:, :, 1] - origin[1]) / resolution).astype(np.int64)
    h, wid = field.shape
    inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < wid)
    values = np.full(paths.shape[:2], np.inf)
    values[inside] = field[rows[inside], cols[inside]]
    on_field = np.isfinite(values).all(axis=1)
    row0 = math.floor((pose[1] - origin[1]) / resolution)
    col0 = math.floor((pose[0] - origin[0]) / resolution)
    here = float(field[row0, col0]) if 0 <= row0 < h and 0 <= col0 < wid else math.inf
    end = values[:, -1]
    if not math.isfinite(here):
        here = float(np.nanmin(np.where(np.isfinite(end), end, np.nan))) if np.isfinite(
            end).any() else 0.0
    progress = np.where(np.isfinite(end), here - end, -math.inf)
    walls_ok = (static_gap >= params.static_margin) & on_field
    safe = walls_ok & (mover_gap >= params.keep_margin)
    # One score, no cliff between safe and unsafe (which made the choice flip from one
    # iteration to the next when nothing quite kept the margin): progress, plus some for
    # room to spare, minus a lot for every centimetre the margin is not kept.
    spare = mover_gap - params.keep_margin
    score = (progress + params.clearance_weight * np.minimum(spare, 0.5)
             + params.violation_weight * np.minimum(spare, 0.0))
    if previous is not None:
        score = score + params.stick * np.all(np.isclose(commands, previous), axis=1)
    if walls_ok.any():
        best = int(np.argmax(np.where(walls_ok, score, -math.inf)))
    else:  # the walls cannot be kept off: the one that comes least close to them
        best = int(np.argmax(np.minimum(static_gap, mover_gap)))
    is_safe = bool(safe[best])
    motion = commands[best:best + 1]
    cmd_v, cmd_w = targets(motion, 0.0, pose[2], headings(motion, pose[2], reference), params)
    return Choice(float(cmd_v[0]), float(cmd_w[0]), is_safe,
                  tuple(float(value) for value in motion[0]))
