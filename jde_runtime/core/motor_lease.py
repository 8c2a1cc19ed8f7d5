"""A driver's command lease: the motors are held when the schema that owns them has sent no
command for a few of its periods, whatever its liveliness says.

Liveliness and STALE (reports stopped for 5 periods and 1 s of wall time) are the crash and
hang detectors of the hierarchy; they are too slow for the motors: a driver stopped with
SIGSTOP keeps its token, and the robot drove on for about a second at full speed before STALE
held it. The lease runs on the schemas' clock (the simulator's, else wall time), renewed by
every command of the owner that the runtime forwards, and expires ``periods`` of the owner's
period after the latest (or after the owner took the motors). On expiry the runtime stops the
base once; the owner's next command renews the lease and drives again (a process that was
only slow goes on).

``grant`` and ``renew`` are called with the runtime's motor lock held (the forwarding path);
``check`` takes it.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

log = logging.getLogger("jde.runtime")


class MotorLease:
    """The current motor owner's lease, in seconds of schema time."""

    def __init__(self, periods: float, lock: threading.Lock, stop: Callable[[], None],
                 enabled: bool = True) -> None:
        self._enabled = enabled  # off in lockstep: a silent driver stops the world there
        self._periods = periods
        self._lock = lock
        self._stop = stop  # stops the base (a zero command from the runtime)
        self._owner: str | None = None
        self._length = 0.0  # s schema time
        self._renewed = 0.0  # s schema time of the latest command (or of the grant)
        self._expired = False
        self.commanded = False  # the owner sent a command since it took the motors

    def grant(self, owner: str | None, period: float, now: float) -> None:
        """``owner`` takes the motors now (None: nobody drives, no lease)."""
        self._owner = owner
        self._length = self._periods * period
        self._renewed = now
        self._expired = False
        self.commanded = False

    def renew(self, name: str, now: float) -> None:
        """A command of ``name`` was forwarded at ``now``."""
        if name == self._owner:
            self._renewed = now
            self._expired = False
            self.commanded = True

    def check(self, now: float, wait: bool) -> None:
        """Stop the base once when the owner's lease has run out at ``now``; without ``wait``
        (on Zenoh's thread, which never waits) a held lock means "at the next check"."""
        if not self._enabled or not self._lock.acquire(blocking=wait):
            return
        try:
            if self._expire(now):
                log.log(logging.WARNING if self.commanded else logging.INFO,
                        "motors held: %s", self.held())
                self._stop()
        finally:
            self._lock.release()

    def _expire(self, now: float) -> bool:
        if self._owner is None or self._expired:
            return False
        if now < self._renewed:  # the clock went back (a simulator reset): a new timeline
            self._renewed = now
            return False
        if now - self._renewed <= self._length:
            return False
        self._expired = True
        return True

    def held(self) -> str:
        """Why the lease holds the motors ("" = it does not)."""
        if not self._expired or self._owner is None:
            return ""
        return (f"{self._owner} sent no motor command for {self._periods:g} periods "
                f"({self._length:.2f} s)")
