"""VFF (paper, section 3.3): READY while a laser point lies in the security rectangle
around the robot (longer at the front). When ACTIVE, repulsion from the laser points plus
attraction along the field gradient, through the fuzzy drive controller, to V and W; each
command carries the seq of the scan it was computed from."""

from __future__ import annotations

from typing import Any

from jde_runtime.protocol import LaserScan, Pose
from jde_runtime.schema import Schema
from navigation.follow import brake
from navigation.vff import VffParams, in_security_area, laser_points, vff_command
from schemas.field_input import FieldInput


class VFF(Schema):
    node = "vff"

    def setup(self) -> None:
        self._settings = VffParams.from_params(self.params)
        self._scan = self.ctx.subscribe(self.ctx.keys.laser, LaserScan)
        self._pose = self.ctx.subscribe(self.ctx.keys.pose, Pose)
        self._field = FieldInput(self.ctx)

    def on_modulate(self, changed: dict[str, Any]) -> None:
        self._settings = VffParams.from_params(self.params)

    def _fresh(self, message: LaserScan | Pose | None) -> bool:
        return (message is not None
                and self.ctx.now() - message.stamp <= float(self.params["input_timeout_s"]))

    def preconditions(self) -> bool:
        scan = self._scan.value
        if not self._fresh(scan):
            return False
        points = laser_points(scan.ranges_array(), scan.angle_min, scan.angle_increment,
                              scan.range_max)
        return in_security_area(points, self._settings.security)

    def iterate(self) -> None:
        if not self.ctx.active:
            return
        scan, pose = self._scan.value, self._pose.value
        if not (self._fresh(scan) and self._fresh(pose)):
            self.ctx.command_motors(0.0, 0.0, stamp=self.ctx.now())
            return
        field = self._field.get(int(self.params["goal_id"]))
        if field is None:
            v, w = brake(pose.v, pose.w, self._settings.drive)
        else:
            command = vff_command(scan.ranges_array(), scan.angle_min, scan.angle_increment,
                                  scan.range_max, field.field, field.resolution, field.origin,
                                  (scan.x, scan.y, scan.theta), pose.v, pose.w, self._settings)
            v, w = command.v, command.w
        self.ctx.command_motors(v, w, stamp=scan.stamp, seq=scan.seq)
