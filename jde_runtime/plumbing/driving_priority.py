"""The real-time priority of a schema process that drives: an actuation schema with a
``realtime_priority`` takes it while it may command the motors (ACTIVE, not suspended) — its
scan → command path then preempts the rest of the stack — and gives it back when it leaves
ACTIVE, is suspended or stops (see :func:`jde_runtime.plumbing.process.set_realtime`)."""

from __future__ import annotations

import logging

from jde_runtime.plumbing.process import set_realtime


class DrivingPriority:
    """The priority this process holds (0 = none), changed only when the wanted one does."""

    def __init__(self, log: logging.Logger) -> None:
        self.log = log
        self.held = 0

    def follow(self, priority: int, driving: bool) -> None:
        wanted = priority if driving else 0
        if wanted != self.held:
            self.held = wanted
            if set_realtime(wanted, self.log) and priority > 0:
                self.log.debug("real-time priority %d %s", priority,
                               "taken" if wanted else "given back")
