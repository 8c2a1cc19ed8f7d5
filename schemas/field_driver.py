"""What Follow-Gradient and VFF share: actuation schemas that drive along Build-Gradient's
distance field. Every iteration while ACTIVE: inputs older than ``input_timeout_s`` → zero
velocity; no field for the current goal yet → brake; otherwise the subclass's command."""

from __future__ import annotations

from jde_runtime.config.settings import SettingsOf
from jde_runtime.core.schema import Schema
from navigation import lookahead, vicinity
from navigation.follow import brake
from robot_interface.messages import LaserScan, Pose
from schemas.field_input import Field, FieldInput
from schemas.navigation_parameters import DriverInputs


class FieldDriver(Schema):
    """Subclasses implement :meth:`fresh_inputs` and :meth:`drive`."""

    settings = SettingsOf(DriverInputs)

    def setup(self) -> None:
        vicinity.warm_up()  # the first iteration must not wait for numba
        lookahead.warm_up()
        self._pose = self.ctx.subscribe(self.ctx.keys.pose, Pose)
        self._field = FieldInput(self.ctx)

    def fresh_inputs(self) -> tuple[float, int] | None:
        """(stamp s, laser seq or 0) of the inputs the command will be computed from, or
        None when they are missing or stale."""
        raise NotImplementedError

    def drive(self, field: Field) -> tuple[float, float]:
        """V (m/s) and W (rad/s) from fresh inputs and the field of the current goal."""
        raise NotImplementedError

    def is_fresh(self, message: LaserScan | Pose | None) -> bool:
        return (message is not None
                and self.ctx.now() - message.stamp <= self.settings.input_timeout_s)

    def iterate(self) -> None:
        if not self.ctx.active:
            return
        inputs = self.fresh_inputs()
        if inputs is None:
            self.ctx.command_motors(0.0, 0.0, stamp=self.ctx.now())
            return
        field = self._field.get(self.settings.goal_id)
        v, w = brake() if field is None else self.drive(field)
        stamp, seq = inputs
        self.ctx.command_motors(v, w, stamp=stamp, seq=seq)
