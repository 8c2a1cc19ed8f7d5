"""Follow-Gradient: field vicinity direction → fuzzy controller → (V, W).

The fuzzy drive controller is shared with VFF: proportional W on the angle error
(saturating at w_max), no advance while the angle error is large, slower as the field value
(distance to the goal) falls when speed control is on, slower near obstacles when a
clearance is given, and (drive control) a bounded increase of |V| and |W| per iteration;
slowing down is never delayed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from navigation._params import from_mapping
from navigation.fuzzy import both, defuzzify, falling, rising
from navigation.grid import Origin, inside, world_to_cell
from navigation.lookahead import look_ahead
from navigation.vicinity import vicinity_direction


@dataclass(frozen=True)
class DriveParams:
    """Fuzzy drive controller parameters (the follow-gradient or vff section)."""

    v_max: float  # m/s, aligned, far from goal and obstacles
    v_near: float  # m/s, at the goal (speed control)
    w_max: float  # rad/s
    w_gain: float  # rad/s per rad of angle error
    angle_ok: float  # rad: V not reduced up to this angle error
    angle_stop: float  # rad: no advance from this angle error on
    angle_linear: float  # rad: W proportional up to here
    angle_saturate: float  # rad: W = ±w_max from here
    speed_control: bool
    slow_distance: float  # m of field value below which speed control slows down
    drive_control: bool
    max_dv: float  # m/s per iteration
    max_dw: float  # rad/s per iteration

    def __post_init__(self) -> None:
        if not 0 <= self.angle_ok < self.angle_stop <= math.pi:
            raise ValueError("need 0 <= angle_ok < angle_stop <= pi")
        if not 0 <= self.angle_linear < self.angle_saturate:
            raise ValueError("need 0 <= angle_linear < angle_saturate")
        if min(self.v_max, self.v_near, self.w_max, self.slow_distance) < 0:
            raise ValueError("speeds and slow_distance must be >= 0")
        if self.max_dv <= 0 or self.max_dw <= 0:
            raise ValueError("max_dv and max_dw must be > 0")

    @classmethod
    def from_params(cls, mapping: Mapping[str, Any]) -> DriveParams:
        return from_mapping(cls, mapping)


@dataclass(frozen=True)
class FollowParams:
    """Follow-Gradient parameters (the ``follow-gradient`` section of params.yaml)."""

    vicinity: int  # cells, 3 or 5
    drive: DriveParams
    lookahead_m: float = 0.0  # m walked down the field at standstill (0: the vicinity)
    lookahead_s: float = 0.0  # s: plus the distance covered at the current speed this long
    turn_accel: float = 0.0  # m/s²: V through the turn ahead keeps v²·κ below it (0: off)

    def __post_init__(self) -> None:
        if self.vicinity not in (3, 5):
            raise ValueError("vicinity must be 3 or 5")
        if min(self.lookahead_m, self.lookahead_s, self.turn_accel) < 0:
            raise ValueError("lookahead_m, lookahead_s and turn_accel must be >= 0")

    @classmethod
    def from_params(cls, mapping: Mapping[str, Any]) -> FollowParams:
        extra = {k: float(mapping[k]) for k in ("lookahead_m", "lookahead_s", "turn_accel")
                 if k in mapping}
        return cls(vicinity=int(mapping["vicinity"]), drive=DriveParams.from_params(mapping),
                   **extra)


@dataclass(frozen=True)
class DriveCommand:
    v: float  # m/s
    w: float  # rad/s
    direction: float | None  # rad, world frame, the direction followed (None: none)
    angle_error: float  # rad, direction − heading, wrapped to (−π, π]


def wrap_angle(angle: float) -> float:
    """Angle in (−π, π]."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def fuzzy_drive(angle_error: float, distance: float, v: float, w: float,
                params: DriveParams, clearance: float = math.inf,
                clearance_stop: float = 0.0, clearance_slow: float = 0.0,
                v_close: float = 0.0) -> tuple[float, float]:
    """(V m/s, W rad/s) from the angle error (rad), the field value at the robot (m, ~ the
    distance to the goal), the current speeds v (m/s), w (rad/s) and optionally the nearest
    obstacle ahead (``clearance`` m; V falls to ``v_close`` between ``clearance_slow`` and
    ``clearance_stop``)."""
    e = abs(angle_error)
    aligned = falling(e, params.angle_ok, params.angle_stop)
    large = 1.0 - aligned
    near = falling(distance, 0.0, params.slow_distance) if params.speed_control else 0.0
    far = 1.0 - near
    if clearance_slow > clearance_stop:
        close = falling(clearance, clearance_stop, clearance_slow)
    else:
        close = 0.0
    open_ = 1.0 - close
    v_target = defuzzify([
        (large, 0.0),
        (both(aligned, open_, far), params.v_max),
        (both(aligned, open_, near), min(params.v_near, params.v_max)),
        (both(aligned, close), min(v_close, params.v_max)),
    ])
    proportional = falling(e, params.angle_linear, params.angle_saturate)
    saturated = rising(e, params.angle_linear, params.angle_saturate)
    w_target = defuzzify([
        (proportional, params.w_gain * angle_error),
        (saturated, math.copysign(params.w_max, angle_error)),
    ])
    w_target = max(-params.w_max, min(params.w_max, w_target))
    if params.drive_control:
        v_target = limit_increase(v, v_target, params.max_dv)
        w_target = limit_increase(w, w_target, params.max_dw)
    return v_target, w_target


def limit_increase(current: float, target: float, step: float) -> float:
    """Drive control (paper, section 4.3): ``target`` with its magnitude grown by at most
    ``step`` beyond ``current``'s. Slowing down (towards zero, or through zero to the other
    sign) is never delayed: only the speed increment is limited, braking is left to the base."""
    if target * current >= 0.0 and abs(target) <= abs(current):
        return target
    base = current if target * current > 0.0 else 0.0
    return base + math.copysign(min(abs(target) - abs(base), step), target)


def field_direction(field: np.ndarray, resolution: float, origin: Origin, x: float, y: float,
                    v: float, vicinity: int, lookahead_m: float = 0.0,
                    lookahead_s: float = 0.0) -> tuple[float, float, float] | None:
    """(direction rad world, field value there, curvature 1/m of the path ahead) that the
    field recommends at (x, y) m for a robot at speed ``v``: towards the end of a walk down
    the field of ``lookahead_m`` + ``lookahead_s`` · |v| m (:mod:`navigation.lookahead`), or
    with ``lookahead_m`` = 0 the paper's steepest cell of the vicinity (curvature 0). None
    at the goal, a local minimum or off the field."""
    if lookahead_m > 0.0:
        ahead = look_ahead(field, resolution, origin, x, y,
                           lookahead_m + lookahead_s * abs(v))
        if ahead is None:
            return None
        # From the robot's cell centre, as the vicinity's direction: the walk's cells are
        # centres, and half a cell of offset is no heading error.
        row, col = world_to_cell(x, y, resolution, origin)
        cx, cy = origin[0] + (col + 0.5) * resolution, origin[1] + (row + 0.5) * resolution
        if math.hypot(ahead.x - cx, ahead.y - cy) < 1e-9:
            return None
        return math.atan2(ahead.y - cy, ahead.x - cx), ahead.value, ahead.curvature
    row, col = world_to_cell(x, y, resolution, origin)
    found = vicinity_direction(field, row, col, vicinity) if inside(
        field.shape, row, col) else None
    return None if found is None else (found.direction, found.value, 0.0)


def turn_speed(curvature: float, turn_accel: float) -> float:
    """m/s: the highest speed through a turn of ``curvature`` (1/m) with a lateral
    acceleration of ``turn_accel`` (m/s²; 0 = no limit)."""
    if turn_accel <= 0.0 or curvature <= 1e-9:
        return math.inf
    return math.sqrt(turn_accel / curvature)


def follow_gradient(field: np.ndarray, resolution: float, origin: Origin,
                    pose: tuple[float, float, float], v: float, w: float,
                    params: FollowParams) -> DriveCommand:
    """One Follow-Gradient iteration: pose (x m, y m, theta rad), current speeds v, w →
    command. At the goal / a local minimum / off the field the robot brakes (V = W = 0)."""
    x, y, theta = pose
    if params.lookahead_m > 0.0:
        found = field_direction(field, resolution, origin, x, y, v, params.vicinity,
                                params.lookahead_m, params.lookahead_s)
        if found is None:
            return DriveCommand(*brake(), None, 0.0)
        direction, value, curvature = found
        row, col = world_to_cell(x, y, resolution, origin)
        here = float(field[row, col]) if inside(field.shape, row, col) else math.inf
        error = wrap_angle(direction - theta)
        cmd_v, cmd_w = fuzzy_drive(error, here if math.isfinite(here) else value, v, w,
                                   params.drive)
        cmd_v = min(cmd_v, turn_speed(curvature, params.turn_accel))
        return DriveCommand(cmd_v, cmd_w, direction, error)
    row, col = world_to_cell(x, y, resolution, origin)
    found = vicinity_direction(field, row, col, params.vicinity) if inside(
        field.shape, row, col) else None
    if found is None:
        return DriveCommand(*brake(), None, 0.0)
    here = float(field[row, col])
    distance = here if math.isfinite(here) else found.value
    error = wrap_angle(found.direction - theta)
    cmd_v, cmd_w = fuzzy_drive(error, distance, v, w, params.drive)
    return DriveCommand(cmd_v, cmd_w, found.direction, error)


def brake() -> tuple[float, float]:
    """(V, W) of a stop: zero at once; drive control never delays braking (the base's brake
    bounds the deceleration)."""
    return 0.0, 0.0
