"""Which motor commands are still fresh when they reach the simulator.

A command carries the sim time of the sensor data it was computed from (``stamp``). After a
network partition heals, queued commands arrive in a burst: computed from a world that has
moved on, they must not drive. Age is measured in wall time (the sim instant ``stamp`` is
mapped to the wall time at which the simulation was there), so the bound means the same at
any sim rate. A stop (V = W = 0) is always applied; an unstamped command (stamp 0) is taken
as it comes (tools and tests); a stamp from the future belongs to another time line (a
previous simulator process) and is refused."""

from __future__ import annotations

import bisect
from collections import deque

from jde_runtime.wire.runtime_messages import MotorCommand

HISTORY = 4096  # (sim, wall) pairs kept: at one per 10 ms step, 40 s of sim time


class CommandFreshness:
    def __init__(self, max_age_s: float) -> None:
        self.max_age_s = max_age_s  # s wall
        self._sims: deque[float] = deque(maxlen=HISTORY)
        self._walls: deque[float] = deque(maxlen=HISTORY)

    def at(self, sim: float, wall: float) -> None:
        """The simulation is at ``sim`` (s) at ``wall`` (s, monotonic)."""
        if self._sims and sim < self._sims[-1]:  # a new run: time starts again
            self._sims.clear()
            self._walls.clear()
        self._sims.append(sim)
        self._walls.append(wall)

    def fresh(self, command: MotorCommand, wall: float) -> bool:
        if (command.v == 0.0 and command.w == 0.0) or command.stamp <= 0.0:
            return True
        if not self._sims or command.stamp > self._sims[-1] + 1e-6:
            return False
        index = bisect.bisect_left(self._sims, command.stamp)
        if index >= len(self._sims) or (index == 0 and command.stamp < self._sims[0]):
            return False  # older than the history
        return wall - self._walls[index] <= self.max_age_s
