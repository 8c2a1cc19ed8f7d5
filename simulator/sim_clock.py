"""Pacing the simulation against the wall clock: real time, × R, or as fast as possible."""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable

MAX_LAG_S = 0.1  # s wall: further behind than this, drop the deficit rather than burst


class Pacer:
    """Keeps sim time at ``rate`` × wall time (rate 0 = no waiting) and measures the rate.

    ``pace(sim_time)`` waits, through ``sleep`` (e.g. ``stop_event.wait``), until the wall
    clock catches up with ``sim_time``. ``rebase`` restarts the reference (after a reset or a
    rate change), so a pause never turns into a burst.
    """

    def __init__(self, rate: float, sleep: Callable[[float], object] = time.sleep,
                 clock: Callable[[], float] = time.perf_counter, window_s: float = 1.0) -> None:
        if rate < 0:
            raise ValueError(f"rate must be >= 0, got {rate}")
        self.rate = float(rate)
        self._sleep = sleep
        self._clock = clock
        self._window_s = window_s
        self._samples: deque[tuple[float, float]] = deque()
        self.rebase(0.0)

    def rebase(self, sim_time: float) -> None:
        self._wall0 = self._clock()
        self._sim0 = sim_time
        self._samples.clear()
        self._samples.append((self._wall0, sim_time))

    def pace(self, sim_time: float) -> None:
        """Record ``sim_time`` (s) and wait until it is due on the wall clock."""
        now = self._clock()
        if self.rate > 0.0:
            ahead = self._wall0 + (sim_time - self._sim0) / self.rate - now
            if ahead > 1e-3:
                self._sleep(ahead)
                now = self._clock()
            elif ahead < -MAX_LAG_S:
                self._wall0, self._sim0 = now, sim_time
        samples = self._samples
        if now - samples[-1][0] >= 0.01:
            samples.append((now, sim_time))
            while len(samples) > 2 and now - samples[1][0] >= self._window_s:
                samples.popleft()

    def measured_rate(self) -> float:
        """Sim seconds per wall second over the last window (0 before any progress)."""
        (wall0, sim0), (wall1, sim1) = self._samples[0], self._samples[-1]
        return (sim1 - sim0) / (wall1 - wall0) if wall1 > wall0 else 0.0
