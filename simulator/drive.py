"""Differential-drive base dynamics: how the body velocity follows a (V, W) command.

Pure functions on the velocity in the robot frame (v forward, u lateral to the left, w
counter-clockwise). The wheels' motors bound the forward and angular accelerations; the tyres
transmit at most ``friction · g`` of horizontal acceleration (friction circle) shared by the
forward push and the lateral grip. A sharp turn at speed therefore slides sideways (drift) and
an abrupt command overshoots, as the real base of the paper's Fig. 8 does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

GRAVITY = 9.81  # m/s²


@dataclass(frozen=True)
class DriveParams:
    radius: float = 0.25  # m
    mass: float = 20.0  # kg
    max_speed: float = 2.0  # m/s, |V| limit
    max_rotation: float = 3.0  # rad/s, |W| limit
    accel: float = 1.5  # m/s², motor-limited forward acceleration
    brake: float = 2.5  # m/s², forward deceleration (also the watchdog stop)
    angular_accel: float = 6.0  # rad/s²
    friction: float = 0.35  # tyre/floor friction coefficient (friction circle, × g)
    # The body's corners (robot frame, m, a convex polygon round the centre); () = the disc
    footprint: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        for name in ("radius", "mass", "max_speed", "max_rotation", "accel", "brake",
                     "angular_accel", "friction"):
            if not getattr(self, name) > 0:
                raise ValueError(f"drive parameter {name} must be > 0")

    @property
    def outer_radius(self) -> float:
        """m, the circle round the body."""
        return max((math.hypot(x, y) for x, y in self.footprint), default=self.radius)


def _toward(value: float, target: float, max_change: float) -> float:
    if target > value + max_change:
        return value + max_change
    if target < value - max_change:
        return value - max_change
    return target


def drive_step(v: float, u: float, w: float, cmd_v: float, cmd_w: float, dt: float,
               p: DriveParams) -> tuple[float, float, float]:
    """New robot-frame velocity (v m/s, u m/s, w rad/s) after ``dt`` s under command
    (cmd_v m/s, cmd_w rad/s), which is clipped to the base's limits.

    The caller rotates the frame: (v, u) are the body velocity expressed in the robot's
    heading at the start of the step.
    """
    cmd_v = min(max(cmd_v, -p.max_speed), p.max_speed)
    cmd_w = min(max(cmd_w, -p.max_rotation), p.max_rotation)
    # Speeding up (same sign, larger magnitude) is motor-limited; slowing down uses the brake.
    speeding_up = cmd_v * v >= 0.0 and abs(cmd_v) > abs(v)
    limit = p.accel if speeding_up else p.brake
    a_forward = (_toward(v, cmd_v, limit * dt) - v) / dt
    # The tyres cancel sideways slip; that force and the motors' push share the contact
    # patch, whose friction circle bounds their sum.
    a_lateral = -u / dt
    grip = p.friction * GRAVITY
    total = math.hypot(a_forward, a_lateral)
    if total > grip:
        scale = grip / total
        a_forward *= scale
        a_lateral *= scale
    new_w = _toward(w, cmd_w, p.angular_accel * dt)
    return v + a_forward * dt, u + a_lateral * dt, new_w

