"""VFF (paper, section 3.3): READY while an echo lies in the security rectangle around the
robot (longer at the front), and for ``hold_s`` after (so control does not flap at the
rectangle's edge). Echoes that left the laser's view are remembered for ``memory_s``
(:mod:`navigation.echo_memory`): the rectangle also covers the robot's sides and back.
When ACTIVE, repulsion from the echoes plus attraction along the field gradient, through the
fuzzy drive controller, to V and W; each command carries the seq of the scan it was computed
from."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from jde_runtime.config.robot_body import RobotSpec
from jde_runtime.config.settings import SettingsOf
from jde_runtime.core.states import SchemaState
from navigation.echo_filter import unexplained
from navigation.echo_filter import warm_up as warm_echo_filter
from navigation.follow import field_direction, fuzzy_drive, wrap_angle
from navigation.footprint import guarded_turn
from navigation.footprint import warm_up as warm_footprint
from navigation.squeeze import squeezes
from navigation.turn_commitment import TurnCommitment
from navigation.virtual_force_field import (
    CONTACT_HAIR,
    clearance_ahead,
    guarded_speed,
    in_security_area,
    path_blocked,
    security_at,
    vff_command,
)
from navigation.virtual_force_field import warm_up as warm_vff
from robot_interface.messages import LaserScan
from schemas.body import vff_params
from schemas.field_driver import FieldDriver
from schemas.field_input import Field
from schemas.navigation_parameters import VffSettings
from schemas.seen_echoes import SeenEchoes

IN_PLACE = 0.05  # m/s: slower than this a command turns the robot in place


class VFF(FieldDriver):
    node = "vff"

    settings = SettingsOf(VffSettings)

    def setup(self) -> None:
        super().setup()
        warm_vff()  # the first iteration must not wait for numba
        warm_echo_filter()
        warm_footprint()
        self._configure()
        # Behind a ROS 2 laser, whose scans fall at any phase of the period: each as it comes.
        self._scan = self.ctx.subscribe(self.ctx.keys.laser, LaserScan,
                                        iterate_on_arrival=self.settings.iterate_on_scan)
        self._invaded_at = -math.inf  # s sim time the rectangle was last invaded
        self._side = 0  # detour side kept while VFF drives round an obstacle

    def _configure(self) -> None:
        self._algorithm = vff_params(self.params)
        self._angular_decel = RobotSpec.from_params(self.params).angular_accel  # rad/s²
        self._echoes = SeenEchoes(self._algorithm.memory_s, self._algorithm.memory_cell,
                                  self._algorithm.window)
        drive = self._algorithm.drive  # a turn is held about as long as a half turn takes
        self._turn = TurnCommitment(drive.angle_ok, math.pi / drive.w_max + 1.0)

    def on_modulate(self, changed: dict[str, Any]) -> None:
        self._configure()

    def on_wake(self) -> None:
        self._echoes.clear()
        self._invaded_at = -math.inf

    def on_state(self, old: SchemaState, new: SchemaState) -> None:
        if new is not SchemaState.ACTIVE:
            self._side = 0
            self._turn.clear()

    def preconditions(self) -> bool:
        scan = self._scan.value
        if not self.is_fresh(scan):
            return False
        now = self.ctx.now()
        if self._invaded(scan, self._echoes.around(scan)):
            self._invaded_at = now
        return 0.0 <= now - self._invaded_at <= self._algorithm.hold_s

    def _invaded(self, scan: LaserScan, points: np.ndarray) -> bool:
        """An echo in the security rectangle (its front as long as the stopping distance at
        the current speed); with ``ignore_mapped``, echoes the field explains (the map's
        obstacles, already avoided by the field) count only inside the contact rectangle."""
        settings = self._algorithm
        pose = self._pose.value
        area = security_at(settings, abs(pose.v) if pose is not None else 0.0)
        field = self._field.get(self.settings.goal_id) if settings.ignore_mapped else None
        if field is None or settings.contact is None:
            return in_security_area(points, area)
        scan_pose = (scan.x, scan.y, scan.theta)
        unknown = unexplained(points, scan_pose, field.field, field.resolution, field.origin)
        if in_security_area(points[unknown], area) or in_security_area(points, settings.contact):
            return True
        if settings.arc_guard and pose is not None and pose.v > 0.0 and guarded_speed(
                points, pose.v, pose.w, settings.contact_guard) < pose.v - 1e-6:
            return True  # on its present arc the body would run into a mapped obstacle
        if settings.way_reach <= 0.0 or not unknown.any():
            return False
        found = field_direction(field.field, field.resolution, field.origin, scan.x, scan.y,
                                pose.v if pose is not None else 0.0, settings.vicinity,
                                settings.lookahead_m, settings.lookahead_s)
        if found is None:
            return False
        return path_blocked(points[unknown], wrap_angle(found[0] - scan.theta),
                            settings.way_half_width, area.front + settings.way_reach)

    def _squeeze(self, field: Field, scan: LaserScan, points: np.ndarray,
                 command: tuple[float, float, float | None]
                 ) -> tuple[float, float, float | None]:
        """Through a gap the body fits (:mod:`navigation.squeeze`), the command (V, W,
        direction) along the attraction instead of ``command``, which turns in place."""
        settings, pose = self._algorithm, self._pose.value
        found = field_direction(field.field, field.resolution, field.origin, scan.x, scan.y,
                                pose.v, settings.vicinity, settings.lookahead_m,
                                settings.lookahead_s)
        if found is None:
            return command
        attraction = wrap_angle(found[0] - scan.theta)
        if not squeezes(points, attraction, settings.way_half_width,
                        settings.guard.radius + CONTACT_HAIR, security_at(settings, 0.0).front):
            return command
        return (*self._towards(found[0], scan, points, found[1]), found[0])

    def _towards(self, direction: float, scan: LaserScan, points: np.ndarray,
                 distance: float = math.inf) -> tuple[float, float]:
        """(V, W) towards ``direction`` (rad, world) through the fuzzy drive, slowed by the
        clearance ahead and the speed guard; ``distance``: the field value (m) there."""
        settings, pose = self._algorithm, self._pose.value
        v, w = fuzzy_drive(wrap_angle(direction - scan.theta), distance, pose.v, pose.w,
                           settings.drive,
                           clearance=clearance_ahead(points, settings.security.half_width),
                           clearance_stop=settings.clearance_stop,
                           clearance_slow=settings.clearance_slow, v_close=settings.v_close)
        return guarded_speed(points, v, w, settings.guard), w

    def fresh_inputs(self) -> tuple[float, int] | None:
        scan = self._scan.value
        if not (self.is_fresh(scan) and self.is_fresh(self._pose.value)):
            return None
        return scan.stamp, scan.seq

    def drive(self, field: Field) -> tuple[float, float]:
        scan, pose = self._scan.value, self._pose.value
        points, remembered = self._echoes.of(scan)
        unexpected = None
        if self._algorithm.ignore_mapped:
            both = np.vstack((points, remembered[0])) if len(remembered[0]) else points
            unexpected = unexplained(both, (scan.x, scan.y, scan.theta), field.field,
                                     field.resolution, field.origin)
        command = vff_command(scan.ranges_array(), scan.angle_min, scan.angle_increment,
                              scan.range_max, field.field, field.resolution, field.origin,
                              (scan.x, scan.y, scan.theta), pose.v, pose.w, self._algorithm,
                              remembered=remembered, side=self._side, points=points,
                              unexpected=unexpected)
        self._side = command.side
        v, w, direction = command.v, command.w, command.direction
        if v < IN_PLACE:
            v, w, direction = self._squeeze(field, scan, self._echoes.around(scan),
                                            (v, w, direction))
        held = self._turn.hold(self.ctx.now(), scan.theta, direction, v < IN_PLACE)
        if held is not None and held != direction:  # still turning to the direction held
            v, w = self._towards(held, scan, self._echoes.around(scan))
        if v < IN_PLACE:  # a polygon turning in place sweeps its corners (its arcs are guarded)
            guard = self._algorithm.guard
            w = guarded_turn(self._echoes.around(scan), w, guard.corners, guard.margin,
                             guard.reaction_s, self._angular_decel)
        return v, w
