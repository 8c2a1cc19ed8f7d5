"""The Zenoh side of a viewer or a recorder: one client session, subscriptions that hand every
sample to a callback, liveliness of the robot's processes, and queries run now and then from
a thread of their own (callbacks never block and never call back into Zenoh)."""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import zenoh

from jde_runtime.security.sensor_gate import SensorGate
from jde_runtime.transport.zenoh_session import ZenohSettings, open_session
from jde_runtime.wire.keys import Keys

log = logging.getLogger("jde.view")
OnSample = Callable[[str, bytes], None]
OnAlive = Callable[[str, bool], None]


def query_raw(session: zenoh.Session, key: str, timeout: float = 2.0,
              accept: Callable[[zenoh.Reply], bool] | None = None) -> bytes | None:
    """The payload of the first good reply to a query on ``key``, or None. With ``accept``,
    every reply as it comes (no consolidation) and only those it accepts (the owner's:
    jde_runtime.security.identity.ReplyGate)."""
    options = {"consolidation": zenoh.ConsolidationMode.NONE} if accept is not None else {}
    try:
        for reply in session.get(key, timeout=timeout, **options):
            if reply.ok is not None and (accept is None or accept(reply)):
                return reply.ok.payload.to_bytes()
    except zenoh.ZError as error:
        log.debug("query %s failed: %s", key, error)
    return None


@dataclass
class Poller:
    """``action(session)`` every ``period`` wall seconds (the first call at once)."""

    period: float
    action: Callable[[zenoh.Session], None]
    due: float = 0.0

    def maybe_run(self, session: zenoh.Session, now: float) -> None:
        if now >= self.due:
            self.due = now + self.period
            self.action(session)


class Source:
    """Subscribes to ``keys_expr`` (and the liveliness of the robot's whole namespace) and
    calls ``pollers`` from :meth:`poll` until ``stop`` is set. Open with :meth:`open`, which
    waits for the router as long as it takes (a view may start before the stack)."""

    def __init__(self, settings: ZenohSettings, key_exprs: Iterable[str], on_sample: OnSample,
                 on_alive: OnAlive, stop: threading.Event) -> None:
        self.settings = settings
        self.keys = Keys(settings.robot, settings.user)  # (its role: its lane of the tree)
        self.key_exprs = list(key_exprs)
        self.on_sample = on_sample
        self.on_alive = on_alive
        self.stop = stop
        self.pollers: list[Poller] = []
        self.session: zenoh.Session | None = None
        self._declared: list[object] = []
        self._sensors: SensorGate | None = None

    def open(self) -> zenoh.Session:
        """Open the session and declare everything; ConnectionError when stopped first."""
        session = open_session(self.settings, stop=self.stop)
        self.session = session
        # With credentials (the secure stack) only the simulator's signed sensor data count,
        # as for the schemas (jde_runtime/security/sensor_gate.py): a rogue's poses are not shown.
        # Its sensor samples wait for the clock that vouches for them, which the key
        # expressions then cover (the view's keys and the recorder's everything do).
        self._sensors = SensorGate(session, self.keys, log, self.stop,
                                   closed=bool(self.settings.user))
        for key_expr in self.key_exprs:
            self._declared.append(session.declare_subscriber(key_expr, self._sample))
        self._declared.append(session.liveliness().declare_subscriber(
            self.keys.everything, self._token, history=True))
        return session

    def _sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        if self._sensors is None:
            self.on_sample(key, sample.payload.to_bytes())
            return
        for admitted_key, admitted in self._sensors.admit(key, sample, (key, sample)):
            self.on_sample(admitted_key, admitted.payload.to_bytes())

    def _token(self, sample: zenoh.Sample) -> None:
        self.on_alive(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)

    def poll(self, tick: float = 0.1) -> None:
        """Run the pollers until ``stop`` (blocking: call it from the thread that may wait)."""
        assert self.session is not None, "open() first"
        while not self.stop.is_set():
            now = time.monotonic()
            for poller in self.pollers:
                if self.stop.is_set():
                    break
                try:
                    poller.maybe_run(self.session, now)
                except zenoh.ZError as error:
                    log.debug("poller failed: %s", error)
            self.stop.wait(tick)

    def close(self) -> None:
        for declared in reversed(self._declared):
            with contextlib.suppress(zenoh.ZError):
                declared.undeclare()
        self._declared.clear()
        if self.session is not None:
            self.session.close()
            self.session = None
