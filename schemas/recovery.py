"""Recovery: an actuation schema, sibling of the drivers, for when progress has stalled.

READY when the distance left to the goal (Navigation's status) has not fallen for
``stall_s`` (time spent yielding to a mover under Give-Way does not count), while it has
attempts left (``attempts`` per goal), and until its manoeuvre is over; when ACTIVE it backs
off a little and turns to face the field's direction, or on later attempts to one side then
the other (:mod:`navigation.stall_recovery`), then hands back to the others. Its turn in
place is guarded as VFF's is (:func:`navigation.footprint.guarded_turn`): a polygon's
corners sweep its outer circle, into what the laser sees beside the robot or saw behind it
(the echoes remembered for ``memory_s``); a disc turns freely. Navigation's
``replan_after_s`` has already put what the laser found in the field by then; when the
attempts are spent, Navigation fails the goal as stuck."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from jde_runtime.config.robot_body import RobotSpec
from jde_runtime.config.settings import SettingsOf
from navigation._params import from_mapping
from navigation.follow import field_direction
from navigation.footprint import as_corners, guarded_turn, outer_radius
from navigation.footprint import warm_up as warm_footprint
from navigation.grid import sample
from navigation.stall_recovery import Manoeuvre, RecoveryParams, StallMonitor, heading_offset
from robot_interface.messages import LaserScan
from schemas.field_driver import FieldDriver
from schemas.field_input import Field
from schemas.navigation_messages import NAVIGATION_SCHEMA, NavigationStatus
from schemas.navigation_parameters import RecoverySettings
from schemas.seen_echoes import SeenEchoes

YIELDING = "give-way"  # the sibling whose waiting is on purpose
BEHIND = 0.15  # m behind the body's middle where the field must be finite to back off


class Recovery(FieldDriver):
    node = "recovery"

    settings = SettingsOf(RecoverySettings)

    def setup(self) -> None:
        super().setup()
        self._algorithm = from_mapping(RecoveryParams, dataclasses.asdict(self.settings))
        self._status = self.ctx.subscribe(self.ctx.keys.schema_status(NAVIGATION_SCHEMA),
                                          NavigationStatus)
        self._monitor = StallMonitor(self._algorithm)
        self._manoeuvre: Manoeuvre | None = None
        self.attempts = 0  # made for the current goal
        warm_footprint()  # the first turn must not wait for numba
        self._scan = self.ctx.subscribe(self.ctx.keys.laser, LaserScan)
        self._configure_body()

    def _configure_body(self) -> None:
        robot = RobotSpec.from_params(self.params)
        self._corners = as_corners(robot.footprint)
        self._margin = max(self.settings.guard_margin, robot.clearance)  # m beyond the body
        self._angular_decel = robot.angular_accel  # rad/s²
        # A turn in place reaches nothing beyond the outer circle and the margin.
        self._echoes = SeenEchoes(self.settings.memory_s, self.settings.memory_cell,
                                  outer_radius(self._corners, robot.radius) + 2 * self._margin)

    def on_modulate(self, changed: dict[str, Any]) -> None:
        self._algorithm = from_mapping(RecoveryParams, dataclasses.asdict(self.settings))
        self._monitor.params = self._algorithm
        self._configure_body()
        if "goal_id" in changed:
            self.attempts = 0

    def on_wake(self) -> None:
        self._monitor.reset(self.ctx.now())
        self._manoeuvre = None
        self._echoes.clear()

    def preconditions(self) -> bool:
        now = self.ctx.now()
        scan = self._scan.value
        if self.is_fresh(scan) and len(self._corners):
            self._echoes.of(scan)  # remember what it sees, for a turn once it is stuck
        if self._manoeuvre is not None:
            if not self._manoeuvre.done:
                return True
            self._manoeuvre = None
            self._monitor.reset(now)
        status = self._status.value
        goal_id = self.settings.goal_id
        if status is None or status.goal_id != goal_id or status.phase != "driving":
            self._monitor.reset(now)
            return False
        stalled = self._monitor.update(now, status.distance_left,
                                       yielding=status.in_control == YIELDING)
        if not stalled or self.attempts >= self._algorithm.attempts:
            return False
        pose = self._pose.value
        if not self.is_fresh(pose):
            return False
        self._manoeuvre = Manoeuvre(self._algorithm, (pose.x, pose.y, pose.theta), now,
                                    heading_offset(self.attempts, self._algorithm))
        self.attempts += 1
        self.ctx.log.info("goal %d: no progress for %.1f s, recovery attempt %d", goal_id,
                          now - self._monitor.since, self.attempts)
        return True

    def fresh_inputs(self) -> tuple[float, int] | None:
        pose = self._pose.value
        return (pose.stamp, 0) if self.is_fresh(pose) else None

    def drive(self, field: Field) -> tuple[float, float]:
        pose, manoeuvre = self._pose.value, self._manoeuvre
        if manoeuvre is None:
            return 0.0, 0.0
        found = field_direction(field.field, field.resolution, field.origin, pose.x, pose.y,
                                0.0, 5, 0.6)
        # The laser sees nothing behind: back off only while the map has room there (the
        # field is finite just behind the body).
        reach = RobotSpec.from_params(self.params).radius * 0.5 + BEHIND
        behind = sample(field.field, pose.x - reach * math.cos(pose.theta),
                        pose.y - reach * math.sin(pose.theta), field.resolution, field.origin)
        v, w = manoeuvre.step((pose.x, pose.y, pose.theta), self.ctx.now(),
                              found[0] if found is not None else None,
                              behind_free=math.isfinite(behind))
        return v, self._guarded(v, w)

    def _guarded(self, v: float, w: float) -> float:
        """W of a turn in place slowed or stopped before a corner comes within the margin of
        an echo (without a fresh scan a polygon does not turn: it cannot see what it would
        sweep)."""
        if v != 0.0 or w == 0.0 or not len(self._corners):
            return w
        scan = self._scan.value
        if not self.is_fresh(scan):
            return 0.0
        return guarded_turn(self._echoes.around(scan), w, self._corners, self._margin,
                            self.settings.guard_reaction_s, self._angular_decel)
