"""The simulator's side of lockstep (see :mod:`jde_runtime.core.lockstep`): it steps only while its
time is below the runtime's latest :class:`~jde_runtime.wire.runtime_messages.StepGrant` of the
current
run, with a bounded wait so a dead or hung runtime cannot freeze the world.

Thread-safe: Zenoh callbacks feed grants and the runtime's liveliness, the simulation thread
asks :meth:`StepGate.may_step` and waits in :meth:`StepGate.wait`, which anything that needs
the simulation thread (a query, a resume) cuts short with :meth:`StepGate.wake`.
"""

from __future__ import annotations

import logging
import threading
import time

from jde_runtime.wire.runtime_messages import StepGrant

log = logging.getLogger("jde.sim")
EPS = 1e-6  # s sim, as the runtime's
WAIT_SLICE_S = 0.05  # s wall: the longest sleep of the simulation thread while it holds
ANNOUNCE_EVERY_S = 1.0  # s wall between two announcements of one hold


class StepGate:
    """Whether the world may take its next step."""

    def __init__(self, wait_s: float) -> None:
        self.wait_s = float(wait_s)
        self._lock = threading.Lock()
        self._event = threading.Event()
        self._grant: StepGrant | None = None
        self._runtime_alive = False
        self._alone = False  # gave up waiting: runs on until the runtime grants again
        self._hold: tuple[int, float] | None = None  # (run, s sim) held at, announced
        self._held_since = 0.0  # s monotonic, when that hold began
        self._announced = 0.0  # s monotonic, its latest announcement
        self.holds = 0  # instants held at (statistics)
        self.gave_up = 0

    # --- fed by Zenoh callbacks -------------------------------------------------------------
    def on_grant(self, grant: StepGrant) -> None:
        with self._lock:
            self._grant = grant
            if self._alone:
                self._alone = False
                log.warning("lockstep: the runtime grants again; holding for it again")
        self._event.set()

    def on_runtime(self, alive: bool) -> None:
        with self._lock:
            self._runtime_alive = alive
        self._event.set()

    def wake(self) -> None:
        """Cut a wait short (a query or a resume needs the simulation thread)."""
        self._event.set()

    # --- the simulation thread -----------------------------------------------------------
    def may_step(self, run: int, now: float) -> bool:
        """True if the world may step from ``now`` (s sim) in ``run``; False: hold here."""
        with self._lock:
            if not self._runtime_alive or self._alone:
                return True  # nobody to wait for: a dead runtime must not freeze the world
            grant = self._grant
        if grant is not None and grant.run == run and (grant.free or now < grant.until - EPS):
            self._hold = None
            return True
        return False

    def idle(self, run: int) -> bool:
        """True unless a bounded grant of ``run`` gates the steps: nobody is waited for (no
        schema awake, no runtime, or it gave up), so racing would only flood every
        subscriber with samples nobody needs (see SimService)."""
        with self._lock:
            grant = self._grant
            gated = self._runtime_alive and not self._alone
        return not (gated and grant is not None and grant.run == run and not grant.free)

    def holding(self, run: int, now: float) -> bool:
        """Hold at ``now`` of ``run``; True when it is to be announced: a new hold, or one
        announced ANNOUNCE_EVERY_S ago (so a runtime that starts meanwhile hears it)."""
        wall = time.monotonic()
        if self._hold == (run, now):
            if wall - self._announced < ANNOUNCE_EVERY_S:
                return False
        else:
            self._hold, self._held_since = (run, now), wall
            self.holds += 1
        self._announced = wall
        return True

    def wait(self) -> None:
        """Wait a slice for a grant; past ``wait_s`` of holding, give up and run alone."""
        self._event.wait(WAIT_SLICE_S)
        self._event.clear()
        if self._hold is not None and time.monotonic() - self._held_since > self.wait_s:
            with self._lock:
                self._alone = True
            self._hold = None
            self.gave_up += 1
            log.warning("lockstep: no grant from the runtime within %.1f s: the world goes "
                        "on without it until it grants again", self.wait_s)
