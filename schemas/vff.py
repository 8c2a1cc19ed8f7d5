"""VFF (paper, section 3.3): READY while an echo lies in the security rectangle around the
robot (longer at the front), and for ``hold_s`` after (so control does not flap at the
rectangle's edge). Echoes that left the laser's view are remembered for ``memory_s``
(:mod:`navigation.echo_memory`): the rectangle also covers the robot's sides and back.
Echoes not in the map (finite field at their cell) that move are tracked
(:class:`~navigation.echo_memory.MoverTracker`): the region a mover sweeps over the next
``mover_horizon_s`` counts as occupied for the rectangle and the speed guard (VFF yields).
When ACTIVE, repulsion from the echoes plus attraction along the field gradient, through the
fuzzy drive controller, to V and W; each command carries the seq of the scan it was computed
from."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from jde_runtime.protocol import LaserScan, Pose
from jde_runtime.schema import Schema
from jde_runtime.states import SchemaState
from navigation import vicinity
from navigation.echo_memory import EchoMemory, MoverTracker
from navigation.follow import brake
from navigation.vff import VffParams, in_security_area, laser_points, vff_command
from schemas.field_input import FieldInput

Perceived = tuple[np.ndarray, tuple[np.ndarray, np.ndarray], np.ndarray]


class VFF(Schema):
    node = "vff"

    def setup(self) -> None:
        vicinity.warm_up()  # the first iteration must not wait for numba
        self._configure()
        self._scan = self.ctx.subscribe(self.ctx.keys.laser, LaserScan)
        self._pose = self.ctx.subscribe(self.ctx.keys.pose, Pose)
        self._field = FieldInput(self.ctx)
        self._invaded_at = -math.inf  # s sim time the rectangle was last invaded
        self._side = 0  # detour side kept while VFF drives round an obstacle

    def _configure(self) -> None:
        self._settings = VffParams.from_params(self.params)
        self._memory = EchoMemory(self._settings.memory_s, self._settings.memory_cell)
        p = self.params
        self._movers = MoverTracker(float(p["mover_lag_s"]), float(p["mover_gap"]),
                                    float(p["mover_min_speed"]), float(p["mover_max_speed"]),
                                    float(p["mover_horizon_s"]), float(p["mover_step_s"]))
        self._perceived_seq = -1  # seq of the scan whose echoes _perceived holds
        self._perceived: Perceived | None = None

    def on_modulate(self, changed: dict[str, Any]) -> None:
        self._configure()

    def on_wake(self) -> None:
        self._memory.clear()
        self._movers.clear()
        self._perceived_seq = -1
        self._invaded_at = -math.inf

    def on_state(self, old: SchemaState, new: SchemaState) -> None:
        if new is not SchemaState.ACTIVE:
            self._side = 0

    def _fresh(self, message: LaserScan | Pose | None) -> bool:
        return (message is not None
                and self.ctx.now() - message.stamp <= float(self.params["input_timeout_s"]))

    def _perceive(self, scan: LaserScan) -> Perceived:
        """(the scan's robot-frame echoes, the remembered ones out of its view, the region
        movers sweep (robot frame)), computed once per scan (preconditions and iterate use
        the same), after remembering its own."""
        if scan.seq != self._perceived_seq:
            self._perceived_seq = scan.seq
            pose = (scan.x, scan.y, scan.theta)
            points = laser_points(scan.ranges_array(), scan.angle_min, scan.angle_increment,
                                  scan.range_max)
            self._memory.add(scan.stamp, pose, points[np.hypot(*points.T) < self._settings.window]
                             if len(points) else points)
            angle_max = scan.angle_min + scan.angle_increment * (scan.count - 1)
            self._perceived = (points, self._memory.out_of_view(
                pose, scan.angle_min, angle_max, scan.angle_increment),
                self._track_movers(scan, points))
        return self._perceived

    def _track_movers(self, scan: LaserScan, points: np.ndarray) -> np.ndarray:
        """Feed the scan's echoes that are not in the map to the mover tracker; return the
        region the movers sweep, robot frame (m). Without a field nothing is unexpected."""
        field = self._field.get(int(self.params["goal_id"]))
        c, s = math.cos(scan.theta), math.sin(scan.theta)
        if field is None or not len(points):
            return np.empty((0, 2))
        world = np.column_stack((scan.x + c * points[:, 0] - s * points[:, 1],
                                 scan.y + s * points[:, 0] + c * points[:, 1]))
        cols, rows = np.floor((world - field.origin) / field.resolution).astype(np.int64).T
        height, width = field.field.shape
        inside = (rows >= 0) & (rows < height) & (cols >= 0) & (cols < width)
        unexpected = np.zeros(len(world), bool)
        unexpected[inside] = np.isfinite(field.field[rows[inside], cols[inside]])
        self._movers.update(scan.stamp, world[unexpected])
        swept = self._movers.swept() - (scan.x, scan.y)
        return np.column_stack((c * swept[:, 0] + s * swept[:, 1],
                                -s * swept[:, 0] + c * swept[:, 1]))

    def preconditions(self) -> bool:
        scan = self._scan.value
        if not self._fresh(scan):
            return False
        points, (hidden, _), swept = self._perceive(scan)
        now = self.ctx.now()
        area = self._settings.security
        if any(in_security_area(p, area) for p in (points, hidden, swept)):
            self._invaded_at = now
        return 0.0 <= now - self._invaded_at <= self._settings.hold_s

    def iterate(self) -> None:
        if not self.ctx.active:
            return
        scan, pose = self._scan.value, self._pose.value
        if not (self._fresh(scan) and self._fresh(pose)):
            self.ctx.command_motors(0.0, 0.0, stamp=self.ctx.now())
            return
        field = self._field.get(int(self.params["goal_id"]))
        if field is None:
            v, w = brake()
        else:
            points, remembered, swept = self._perceive(scan)
            command = vff_command(scan.ranges_array(), scan.angle_min, scan.angle_increment,
                                  scan.range_max, field.field, field.resolution, field.origin,
                                  (scan.x, scan.y, scan.theta), pose.v, pose.w, self._settings,
                                  remembered=remembered, side=self._side, points=points,
                                  swept=swept)
            v, w, self._side = command.v, command.w, command.side
        self.ctx.command_motors(v, w, stamp=scan.stamp, seq=scan.seq)
