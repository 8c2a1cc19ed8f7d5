"""Give-Way: an actuation schema that yields to what moves. READY while a tracked mover (the
tracker's stimulus) is on a collision course with the robot's way down the field, and for
``hold_s`` after; when ACTIVE, the sampled motion that keeps clear of the movers' predicted
positions and of every other echo, with the most progress (:mod:`navigation.yield_planning`): it
slows, waits, steps aside or backs off, as keeping clear needs. Navigation's arbitration puts
it before VFF and Follow-Gradient."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from jde_runtime.config.settings import SettingsOf
from jde_runtime.core.states import SchemaState
from navigation.echo_filter import to_world
from navigation.follow import field_direction
from navigation.lookahead import walk_path
from navigation.virtual_force_field import laser_points
from navigation.virtual_force_field import warm_up as warm_vff
from navigation.yield_planning import Mover, choose, threat
from navigation.yield_planning import warm_up as warm_giveway
from robot_interface.messages import LaserScan
from schemas.body import give_way_params
from schemas.field_driver import FieldDriver
from schemas.field_input import Field
from schemas.navigation_messages import TRACKS_STIMULUS, TrackedObstacles
from schemas.navigation_parameters import GiveWaySettings

ECHO_CELL = 0.05  # m: static echoes are thinned to one per cell of this size


class GiveWay(FieldDriver):
    node = "give-way"

    settings = SettingsOf(GiveWaySettings)

    def setup(self) -> None:
        super().setup()
        warm_vff()  # laser_points' kernel
        warm_giveway()  # the gaps' kernel
        self._algorithm = give_way_params(self.params)
        self._scan = self.ctx.subscribe(self.ctx.keys.laser, LaserScan)
        self._tracks = self.ctx.subscribe(self.ctx.keys.stimulus(TRACKS_STIMULUS),
                                          TrackedObstacles)
        self._threat_at = -math.inf
        self._previous = None
        self.last_gap = math.inf  # m, the latest threat's (for tests and logs)

    def on_modulate(self, changed: dict[str, Any]) -> None:
        self._algorithm = give_way_params(self.params)

    def on_wake(self) -> None:
        self._threat_at = -math.inf
        self._previous: tuple[float, float, float, float] | None = None

    def on_state(self, old: SchemaState, new: SchemaState) -> None:
        if new is not SchemaState.ACTIVE:
            self._previous = None

    def _movers(self, everyone: bool = False) -> list[Mover]:
        """The tracked movers; with ``everyone``, the other tracks too, standing still (a
        person who stopped is kept clear of as one, not as a wall)."""
        tracks = self._tracks.value
        if not self.is_fresh(tracks):
            return []
        return [Mover(t.x, t.y, t.vx, t.vy, t.radius) if t.moving
                else Mover(t.x, t.y, 0.0, 0.0, t.radius)
                for t in tracks.obstacles if t.moving or everyone]

    def preconditions(self) -> bool:
        pose, now = self._pose.value, self.ctx.now()
        field = self._field.get(self.settings.goal_id)
        movers = self._movers()
        if movers and field is not None and self.is_fresh(pose):
            settings = self._algorithm
            reach = settings.horizon_s * max(abs(pose.v), settings.min_speed)
            course = walk_path(field.field, field.resolution, field.origin, pose.x, pose.y,
                               reach)
            self.last_gap = threat(course, abs(pose.v), movers, settings,
                                   (field.field, field.resolution, field.origin))
            if self.last_gap < settings.threat_margin:
                self._threat_at = now
        return 0.0 <= now - self._threat_at <= self.settings.hold_s

    def fresh_inputs(self) -> tuple[float, int] | None:
        scan, pose = self._scan.value, self._pose.value
        if not (self.is_fresh(scan) and self.is_fresh(pose)):
            return None
        return scan.stamp, scan.seq

    def drive(self, field: Field) -> tuple[float, float]:
        scan, pose = self._scan.value, self._pose.value
        movers = self._movers(everyone=True)
        points = laser_points(scan.ranges_array(), scan.angle_min, scan.angle_increment,
                              scan.range_max)
        echoes = to_world(points, (scan.x, scan.y, scan.theta))
        for mover in movers:  # a mover's own echoes are not walls
            keep = np.hypot(echoes[:, 0] - mover.x, echoes[:, 1] - mover.y) > mover.radius + 0.25
            echoes = echoes[keep]
        if len(echoes):
            echoes = np.unique(np.round(echoes / ECHO_CELL), axis=0) * ECHO_CELL
        found = field_direction(field.field, field.resolution, field.origin, pose.x, pose.y,
                                pose.v, 5, 0.5)
        choice = choose((pose.x, pose.y, pose.theta), pose.v, pose.w, movers, echoes,
                        field.field, field.resolution, field.origin, self._algorithm,
                        reference=found[0] if found is not None else None,
                        previous=self._previous)
        self._previous = choice.motion
        return choice.v, choice.w
