"""Follow-Gradient (paper, section 3.2): every 100 ms, the orientation of the lowest field
value in the vicinity of the robot's cell, through the fuzzy drive controller, to V and W.
Its preconditions are always true, so it holds the motors whenever VFF is not READY."""

from __future__ import annotations

from typing import Any

from jde_runtime.config.settings import SettingsOf
from navigation.follow import follow_gradient
from schemas.body import follow_params
from schemas.field_driver import FieldDriver
from schemas.field_input import Field
from schemas.navigation_parameters import FollowGradientSettings


class FollowGradient(FieldDriver):
    node = "follow-gradient"

    settings = SettingsOf(FollowGradientSettings)

    def setup(self) -> None:
        super().setup()
        self._algorithm = follow_params(self.params)

    def on_modulate(self, changed: dict[str, Any]) -> None:
        self._algorithm = follow_params(self.params)

    def preconditions(self) -> bool:
        return True

    def fresh_inputs(self) -> tuple[float, int] | None:
        pose = self._pose.value
        return (pose.stamp, 0) if self.is_fresh(pose) else None

    def drive(self, field: Field) -> tuple[float, float]:
        pose = self._pose.value
        command = follow_gradient(field.field, field.resolution, field.origin,
                                  (pose.x, pose.y, pose.theta), pose.v, pose.w, self._algorithm)
        return command.v, command.w
