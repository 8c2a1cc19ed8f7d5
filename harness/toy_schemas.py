"""Toy schemas for the runtime tests (``jde-schema NAME --class harness.toy_schemas:X``).

A child's preconditions are the existence of a file (``ready_file``), so a test flips them
from outside without any extra Zenoh key.
"""

from __future__ import annotations

import os
import time

from jde_runtime.core.schema import Schema
from jde_runtime.core.states import SchemaKind, SchemaState
from jde_runtime.wire.runtime_messages import MotorCommand
from robot_interface.messages import LaserScan, Pose


class ToyChild(Schema):
    """READY while ``ready_file`` exists; when ACTIVE commands the motors with V = ``v``.

    With ``rogue`` it also publishes motor commands in every state, bypassing the
    framework's own check, to prove that the runtime gate alone keeps them out.
    """

    def preconditions(self) -> bool:
        return os.path.exists(self.params["ready_file"])

    def iterate(self) -> None:
        v = float(self.params.get("v", 0.0))
        if self.params.get("rogue"):
            self.ctx.publish(self.ctx.keys.schema_motors(self.ctx.name),
                             MotorCommand(v=v, w=0.0, source=self.ctx.name))
        else:
            self.ctx.command_motors(v, 0.0)


class HungChild(ToyChild):
    """A :class:`ToyChild` whose first iteration as ACTIVE never ends: a busy loop holding the
    interpreter (a driver's bug, at its real-time priority when it has one)."""

    def iterate(self) -> None:
        while self.ctx.active:
            pass


class ToyParent(Schema):
    """Wakes the children listed in ``children`` (comma separated) while ACTIVE, re-waking
    any that fell asleep; its arbitration prefers the order of ``priority``. With
    ``arbitration_log`` each arbitration it is asked for adds a line to that file; with
    ``arbitration_delay_s`` it answers that late (so a faster rival's reply comes first)."""

    def _names(self, param: str) -> list[str]:
        return [name for name in str(self.params.get(param, "")).split(",") if name]

    def preconditions(self) -> bool:
        ready_file = self.params.get("ready_file", "")
        return not ready_file or os.path.exists(ready_file)

    def iterate(self) -> None:
        if not self.ctx.active:
            return
        for child in self._names("children"):
            if self.ctx.child_state(child) is SchemaState.SLEPT:
                self.ctx.wake(child)

    def arbitrate(self, ready: list[str], awake: list[str]) -> str | None:
        if self.params.get("arbitration_log"):
            with open(self.params["arbitration_log"], "a") as log:
                log.write(f"{','.join(ready)}|{','.join(awake)}\n")
        time.sleep(float(self.params.get("arbitration_delay_s", 0.0)))
        for name in self._names("priority"):
            if name in ready:
                return name
        return None


class ToyPerception(Schema):
    """A perceptive schema that only iterates."""

    kind = SchemaKind.PERCEPTIVE


class ArrivalPerception(Schema):
    """A perceptive schema that iterates on each laser scan as it arrives (as well as on its
    period) and keeps the latest pose without iterating on it."""

    kind = SchemaKind.PERCEPTIVE

    def setup(self) -> None:
        self.ctx.subscribe(self.ctx.keys.laser, LaserScan, iterate_on_arrival=True)
        self.ctx.subscribe(self.ctx.keys.pose, Pose)


class ToggleChild(Schema):
    """Preconditions flip by themselves every ``toggle_every`` iterations (benchmarks)."""

    def on_wake(self) -> None:
        self._iterations = 0

    def preconditions(self) -> bool:
        self._iterations += 1
        return (self._iterations // int(self.params["toggle_every"])) % 2 == 1
