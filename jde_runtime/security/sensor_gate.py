"""A schema's check of the simulator's sensor data (jde_runtime/security/sensor_signing.py): which
public key the runtime names for each sensor key, fetched off Zenoh's threads, and the drop of
every sample not signed under it (counted, logged at most once per key every 5 s)."""

from __future__ import annotations

import logging
import threading
import time

import zenoh

from jde_runtime.security.sensor_signing import SensorVerifier
from jde_runtime.transport.query import valid_replies
from jde_runtime.wire.codec import DropCounter
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import TreeReply

REFRESH_S = 1.0  # s, wall: the runtime's tree is asked at most this often


class SensorGate:
    """``accept(key, sample)`` for the Dispatcher. ``closed`` (a process with credentials: the
    secure stack): True only for a genuine sensor sample, and False on a key the runtime names
    no owner for yet (else a rogue's samples would count until the first tree fetch); a
    background thread refreshes the table when a sample finds it empty or stale (the
    simulator restarted with a new key pair). Not ``closed`` (the plain loopback stack):
    every sample is taken unchecked."""

    def __init__(self, session: zenoh.Session, keys: Keys, log: logging.Logger,
                 stop: threading.Event, closed: bool) -> None:
        self._session = session
        self._keys = keys
        self._sensors = frozenset((keys.clock, keys.laser, keys.pose, keys.collision))
        self._table: dict[str, SensorVerifier] = {}
        self._verifiers: dict[str, SensorVerifier] = {}  # by public key: one seq state each
        self._wanted = threading.Event()
        self._stop = stop
        self._closed = closed
        self._log = log
        self.drops = DropCounter(log, what="sensor sample")
        threading.Thread(target=self._refresher, name="sensor-owners", daemon=True).start()

    def accept(self, key: str, sample: zenoh.Sample) -> bool:
        # The plain loopback stack trusts every local user (README, threat model): no check,
        # and no signature check on the motor path where nobody asked for one.
        if key not in self._sensors or not self._closed:
            return True
        verifier = self._table.get(key)
        if verifier is None:
            self._wanted.set()
            self.drops.drop(key, "the runtime names no simulator for it yet")
            return False
        attachment = sample.attachment
        why = verifier.check(str(sample.key_expr), sample.payload.to_bytes(),
                             attachment.to_bytes() if attachment is not None else b"")
        if why is None:
            return True
        self._wanted.set()
        self.drops.drop(key, why)
        return False

    def _refresher(self) -> None:
        while not self._stop.is_set():
            if not self._wanted.wait(0.5):
                continue
            self._wanted.clear()
            started = time.monotonic()
            try:
                self._refresh()
            except zenoh.ZError:
                return  # the session closed
            except Exception:  # a bad reply must not end the checks: retried on the next want
                self._log.exception("could not fetch the sensor owners from the runtime")
            self._stop.wait(max(0.0, REFRESH_S - (time.monotonic() - started)))

    def _refresh(self) -> None:
        for _, tree in valid_replies(self._session, self._keys.tree, TreeReply, 1.0):
            table = {}
            for owner in tree.owners:
                if owner.key in self._sensors and owner.public_key:
                    verifier = self._verifiers.get(owner.public_key)
                    if verifier is None:
                        verifier = self._verifiers[owner.public_key] = SensorVerifier(
                            owner.public_key)
                    table[owner.key] = verifier
            self._table = table
            return
