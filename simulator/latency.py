"""Command latency: wall time from a LaserScan's publication to the MotorCommand computed
from it (matched by the scan's ``seq``) reaching the simulator. Thread-safe."""

from __future__ import annotations

import threading
from collections import OrderedDict, deque

import numpy as np

REMEMBERED_SCANS = 512  # scans awaiting a command; older ones are forgotten


class LatencyTracker:
    """Rolling percentiles over the last ``window`` matched commands."""

    def __init__(self, window: int = 2000) -> None:
        if window < 1:
            raise ValueError(f"latency window must be >= 1, got {window}")
        self._lock = threading.Lock()
        self._published: OrderedDict[int, float] = OrderedDict()  # seq → wall s
        self._samples: deque[float] = deque(maxlen=window)  # ms

    def published(self, seq: int, wall: float) -> None:
        with self._lock:
            self._published[seq] = wall
            if len(self._published) > REMEMBERED_SCANS:
                self._published.popitem(last=False)

    def received(self, seq: int, wall: float) -> float | None:
        """A command computed from scan ``seq`` arrived at ``wall`` s; only the first command
        per scan counts (later ones measure the sender, not the path). Its latency (ms), or
        None when it does not count."""
        if seq <= 0:
            return None
        with self._lock:
            sent = self._published.pop(seq, None)
            if sent is None:
                return None
            self._samples.append((wall - sent) * 1000.0)
            return self._samples[-1]

    def percentiles(self) -> tuple[float, float, int]:
        """(p50 ms, p99 ms, samples); zeros before any sample."""
        with self._lock:
            samples = np.fromiter(self._samples, dtype=np.float64)
        if samples.size == 0:
            return 0.0, 0.0, 0
        p50, p99 = np.percentile(samples, [50.0, 99.0])
        return float(p50), float(p99), int(samples.size)

