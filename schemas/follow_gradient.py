"""Follow-Gradient (paper, section 3.2): every 100 ms, the orientation of the lowest field
value in the vicinity of the robot's cell, through the fuzzy drive controller, to V and W.
Its preconditions are always true, so it holds the motors whenever VFF is not READY."""

from __future__ import annotations

from typing import Any

from jde_runtime.protocol import Pose
from jde_runtime.schema import Schema
from navigation import vicinity
from navigation.follow import FollowParams, brake, follow_gradient
from schemas.field_input import FieldInput


class FollowGradient(Schema):
    node = "follow-gradient"

    def setup(self) -> None:
        vicinity.warm_up()  # the first iteration must not wait for numba
        self._settings = FollowParams.from_params(self.params)
        self._pose = self.ctx.subscribe(self.ctx.keys.pose, Pose)
        self._field = FieldInput(self.ctx)

    def on_modulate(self, changed: dict[str, Any]) -> None:
        self._settings = FollowParams.from_params(self.params)

    def preconditions(self) -> bool:
        return True

    def iterate(self) -> None:
        if not self.ctx.active:
            return
        pose = self._pose.value
        if pose is None or self.ctx.now() - pose.stamp > float(self.params["input_timeout_s"]):
            self.ctx.command_motors(0.0, 0.0, stamp=self.ctx.now())
            return
        field = self._field.get(int(self.params["goal_id"]))
        if field is None:
            v, w = brake()
        else:
            command = follow_gradient(field.field, field.resolution, field.origin,
                                      (pose.x, pose.y, pose.theta), pose.v, pose.w,
                                      self._settings)
            v, w = command.v, command.w
        self.ctx.command_motors(v, w, stamp=pose.stamp)
