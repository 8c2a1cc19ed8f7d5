"""When the ROS 2 robot may move: the command lease and the freshness of its inputs.

Transport-free and clock-free (every call says what time it is, in seconds of a monotonic
clock), so the rules are tested without ROS or Zenoh. The robot moves only while all hold:

- the runtime is alive (its liveliness token: a SIGKILLed runtime is noticed in milliseconds);
- a motor command arrived within the lease (``lease_s``);
- the laser and the pose were heard within ``stale_s`` (a robot whose driver went silent
  must not be driven blind);
- the last usable inputs were usable (a bad scan or odometry counts as none).

Otherwise it is held still: one zero Twist when it stops moving, and every command that
arrives while it is held becomes a zero Twist too. :attr:`MotorGuard.reason` says why, for
the node's one log line per change.
"""

from __future__ import annotations

import math
import threading


class MotorGuard:
    """Thread-safe: commands come from Zenoh's thread, inputs and ticks from the executor."""

    def __init__(self, lease_s: float, stale_s: float) -> None:
        if not (lease_s > 0.0 and stale_s > 0.0):
            raise ValueError(f"the command lease ({lease_s}) and the input timeout "
                             f"({stale_s}) must be > 0 s")
        self.lease_s = lease_s
        self.stale_s = stale_s
        self._lock = threading.Lock()
        self._command_at = -math.inf
        self._heard: dict[str, float] = {"laser": -math.inf, "pose": -math.inf}
        self._runtime = False
        self._moving = False  # the last Twist sent was not a stop
        self.reason = "no motor command yet"  # why the robot is held ("" = it may move)
        self.cause = "lease"  # what holds it, one word ("" = nothing): runtime, laser, pose, lease

    def heard(self, what: str, now: float) -> None:
        """A usable ``laser`` or ``pose`` arrived."""
        with self._lock:
            self._heard[what] = now

    def runtime(self, alive: bool) -> None:
        with self._lock:
            self._runtime = alive

    def _problem(self, now: float) -> str:
        """Why the robot may not move now ("" = it may); sets :attr:`cause`."""
        self.cause = ""
        if not self._runtime:
            self.cause = "runtime"
            return "the runtime is not running"
        for what, at in self._heard.items():
            if now - at > self.stale_s:
                self.cause = what
                age = "never heard" if at == -math.inf else f"silent for {now - at:.2f} s"
                return f"the {what} is {age} (limit {self.stale_s:g} s)"
        if now - self._command_at > self.lease_s:
            self.cause = "lease"
            return f"no motor command for {self.lease_s:g} s (the lease)"
        return ""

    def command(self, v: float, w: float, now: float) -> tuple[float, float]:
        """A command from the runtime: what to send (a stop while the robot is held)."""
        with self._lock:
            self._command_at = now
            self.reason = self._problem(now)
            if self.reason:
                v = w = 0.0
            self._moving = v != 0.0 or w != 0.0
            return v, w

    def tick(self, now: float) -> bool:
        """Call often (a fraction of the lease): True when a stop must be sent now because
        the robot was moving and may no longer."""
        with self._lock:
            self.reason = self._problem(now)
            if self.reason and self._moving:
                self._moving = False
                return True
            return False

    def stopped(self) -> None:
        """A stop was sent for another reason (shutting down)."""
        with self._lock:
            self._moving = False
