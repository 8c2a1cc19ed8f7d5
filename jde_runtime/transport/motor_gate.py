"""The runtime's motor gate: only the motor owner's commands reach the robot.

Motor commands bypass the runtime's worker, which may be waiting for a parent's arbitration:
each is forwarded at once on Zenoh's thread (the hosted router's), which must never wait. So
the forwarded put sheds instead of blocking (a simulator that does not read gets the next,
fresher command), and while the worker holds the lock the command goes to a thread of its own
instead. (That thread for every command cost a wake-up: 0.30-0.35 ms p50 from reception to
forwarding, against 0.13-0.14 ms at once, with the motor path at a real-time priority.) The
lock makes "publish a state change + change the owner" atomic with respect to forwarding, so
no command of a schema is forwarded after it was published non-ACTIVE.
"""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Callable

import zenoh

from jde_runtime.core.hierarchy import Hierarchy
from jde_runtime.core.motor_lease import MotorLease
from jde_runtime.security.authenticity import Signed
from jde_runtime.wire.codec import DropCounter
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import MotorCommand

log = logging.getLogger("jde.runtime")

STOP = MotorCommand(v=0.0, w=0.0, source="runtime").encode()


class MotorGate:
    """Forwards the motor owner's commands to ``keys.motors``, stops the robot when nobody
    drives, and keeps the owner's lease (:mod:`jde_runtime.core.motor_lease`)."""

    def __init__(self, keys: Keys, hierarchy: Hierarchy, lease_periods: float,
                 genuine: Callable[[str, Signed, str], bool],
                 schema_now: Callable[[], float], lockstep: bool) -> None:
        self._keys = keys
        self._hierarchy = hierarchy
        self._genuine = genuine
        self._schema_now = schema_now
        # Commands of a schema that just lost the motors are normal during a handover.
        self._gated = DropCounter(log, what="motor command of a non-owner", level=logging.DEBUG)
        self.owner: str | None = None
        self.lock = threading.Lock()
        # In lockstep a silent driver stops the world too: no lease. Its stop sheds rather
        # than blocks: the lease is checked on Zenoh's thread.
        self.lease = MotorLease(lease_periods, self.lock, lambda: self._forwarded.put(STOP),
                                enabled=not lockstep)
        self._queue: queue.Queue[tuple[str, MotorCommand, Signed] | None] = queue.Queue()
        self._forwarder = threading.Thread(target=self._forward_queued, name="runtime-motors",
                                           daemon=True)

    def start(self, motors: zenoh.Publisher, forwarded: zenoh.Publisher) -> None:
        """``motors`` blocks (the worker's puts), ``forwarded`` sheds (Zenoh's thread's)."""
        self._motors, self._forwarded = motors, forwarded
        self._forwarder.start()

    def stop(self) -> None:
        self._queue.put(None)
        self._forwarder.join(timeout=2.0)

    def submit(self, name: str, command: MotorCommand, message: Signed) -> None:
        """On Zenoh's thread: forward at once, or through the forwarder while the worker
        holds the lock."""
        if not self.forward(name, command, message, wait=False):
            self._queue.put((name, command, message))

    def _forward_queued(self) -> None:
        while (item := self._queue.get()) is not None:
            self.forward(*item)

    def forward(self, name: str, command: MotorCommand, message: Signed,
                wait: bool = True) -> bool:
        """Forward ``name``'s command if it owns the motors; False (nothing done) when not
        ``wait``ing and the worker holds the motor lock."""
        if not self._genuine(name, message, self._keys.schema_motors(name)):
            return True
        if not self.lock.acquire(blocking=wait):
            return False
        try:
            if name != self.owner:
                self._gated.drop(self._keys.schema_motors(name),
                                 f"{name} does not own the motors")
                return True
            self.lease.renew(name, self._schema_now())
            (self._motors if wait else self._forwarded).put(self._as_forwarded(name, command,
                                                                                message))
            return True
        finally:
            self.lock.release()

    @staticmethod
    def _as_forwarded(name: str, command: MotorCommand, message: Signed) -> bytes:
        """The command as the motors get it: from ``name``, without the schema's MAC. The
        received payload decoded to ``command`` with no unknown field, so when it already
        names its sender it is what a new encoding would say (the simulator decodes both to
        the same command), and it goes on as it came: no MotorCommand built and encoded on
        the motor path."""
        if command.source == name:
            return message.payload
        return MotorCommand(v=command.v, w=command.w, source=name, stamp=command.stamp,
                            seq=command.seq).encode()

    def update_owner(self) -> None:
        """The hierarchy may have a new motor owner; called with :attr:`lock` held."""
        owner = self._hierarchy.motor_owner()
        if owner == self.owner:
            return
        held = self._hierarchy.held_by()
        log.log(logging.WARNING if held else logging.INFO, "motors: %s → %s%s",
                self.owner or "nobody", owner or "nobody",
                f" (held still: {held})" if held else "")
        self.owner = owner
        period = self._hierarchy.schemas[owner].period if owner is not None else 0.0
        self.lease.grant(owner, period, self._schema_now())
        if owner is None:
            # Nobody drives any more: stop the robot instead of letting it coast on the
            # last command until the simulator's watchdog fires.
            self._motors.put(STOP)
