"""The schema clock: simulator time when a simulator publishes it, wall time otherwise."""

from __future__ import annotations

import threading
import time
from enum import StrEnum

from jde_runtime.wire.runtime_messages import Clock


class ClockMode(StrEnum):
    SIM = "sim"
    """Only the simulator's Clock counts; nothing iterates before it is heard."""

    WALL = "wall"
    """time.time(): for schemas that run without a simulator (tests, real robots)."""

    AUTO = "auto"
    """Wall time until the first simulator Clock arrives, sim time from then on."""


class SchemaClock:
    """Thread-safe: the transport thread feeds :meth:`on_clock`, the schema thread reads."""

    def __init__(self, mode: ClockMode) -> None:
        self.mode = mode
        self._lock = threading.Lock()
        self._sim: float | None = None
        self._run = -1
        self._epoch = 0

    def on_clock(self, clock: Clock) -> None:
        with self._lock:
            if self._sim is None or clock.run != self._run or clock.stamp < self._sim:
                self._epoch += 1  # a new time line: schedules restart from now
            self._sim, self._run = clock.stamp, clock.run

    @property
    def uses_sim(self) -> bool:
        return self.mode is ClockMode.SIM or (self.mode is ClockMode.AUTO and
                                              self._sim is not None)

    @property
    def run(self) -> int:
        """The simulator run of the latest clock (-1 before any)."""
        return self._run

    @property
    def epoch(self) -> int:
        """Changes whenever time jumps (first sim clock, simulator reset)."""
        return self._epoch

    def now(self) -> float | None:
        """Seconds, or None in SIM mode before the simulator is heard."""
        if self.mode is ClockMode.WALL:
            return time.time()
        with self._lock:
            if self._sim is not None:
                return self._sim
        return None if self.mode is ClockMode.SIM else time.time()
