"""A reader's check of the simulator's sensor data (jde_runtime/security/sensor_signing.py): which
public key the runtime names for each sensor key, fetched off Zenoh's threads; each laser, pose
and collision sample held, unseen, until a clock signed under that key lists its digest; and
the drop of every sample no verified clock lists, of every clock not signed under it, and of
every replay (counted, logged at most once per key every 5 s)."""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

import zenoh

from jde_runtime.security.sensor_signing import (
    SensorVerifier,
    sample_digest,
    sample_seq,
    sealed_keys,
)
from jde_runtime.transport.query import valid_replies
from jde_runtime.wire.codec import DropCounter
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import TreeReply

REFRESH_S = 1.0  # s, wall: the runtime's tree is asked at most this often
# A sample is listed by the clock after it; one the next clocks do not list either is not the
# simulator's (two: a sample racing its clock between two Zenoh threads of a reader).
CLOCKS_WAITED = 2
MAX_HELD = 64  # samples held at most (a flood of forged ones pushes out the oldest)

Admitted = list[Any]  # what came with each sample let through, in order


@dataclass
class _Held:
    key: str
    sample: zenoh.Sample
    carried: Any  # what came with it, handed on when it is admitted
    seq: bytes
    digest: bytes
    clocks: int = 0  # verified clocks seen since it came, none listing it


class SensorGate:
    """``admit(key, sample, carried)`` for the Dispatcher: what to hand to the handlers now,
    in order, i.e. the ``carried`` given with each sample let through (the Dispatcher's: the
    sample and its handlers' deliveries, which no handler sees before). ``closed`` (a process
    with credentials: the secure stack): a clock is admitted when it is signed under the key
    the runtime names (and no sample before that, else a rogue's samples would count until
    the first tree fetch), and with it, first, each held sensor sample it lists; a background
    thread refreshes the table when a sample finds it empty or stale (the simulator restarted
    with a new key pair). Not ``closed`` (the plain loopback stack): every sample is admitted
    unchecked, at once."""

    def __init__(self, session: zenoh.Session, keys: Keys, log: logging.Logger,
                 stop: threading.Event, closed: bool) -> None:
        self._session = session
        self._keys = keys
        self.clock_key, self._listed_keys = sealed_keys(keys)
        self._sensors = self._listed_keys | {self.clock_key}
        self._table: dict[str, SensorVerifier] = {}
        self._verifiers: dict[str, SensorVerifier] = {}  # by public key: one seq state each
        self._held: deque[_Held] = deque()
        # What the last verified clocks list: for a sample that comes after its clock.
        self._listed: deque[frozenset[bytes]] = deque(maxlen=CLOCKS_WAITED)
        self._lock = threading.Lock()  # a reader may have a Zenoh thread per subscriber
        self._wanted = threading.Event()
        self._stop = stop
        self.closed = closed
        self._log = log
        self.drops = DropCounter(log, what="sensor sample")
        threading.Thread(target=self._refresher, name="sensor-owners", daemon=True).start()

    def admit(self, key: str, sample: zenoh.Sample, carried: Any) -> Admitted:
        # The plain loopback stack trusts every local user (README, threat model): no check,
        # and no signature check on the motor path where nobody asked for one.
        if key not in self._sensors or not self.closed:
            return [carried]
        verifier = self._table.get(self.clock_key)
        if verifier is None:
            self._wanted.set()
            self.drops.drop(key, "the runtime names no simulator for it yet")
            return []
        attachment = sample.attachment
        raw = attachment.to_bytes() if attachment is not None else b""
        key_expr = str(sample.key_expr)
        if key == self.clock_key:
            return self._on_clock(verifier, key, sample, carried, key_expr, raw)
        seq = sample_seq(raw)
        if seq is None:
            self.drops.drop(key, "no sequence number of the simulator")
            return []
        held = _Held(key, sample, carried, seq,
                     sample_digest(key_expr, seq, sample.payload.to_bytes()))
        with self._lock:
            if any(held.digest in digests for digests in self._listed):  # its clock came first
                return self._fresh(verifier, held)
            self._held.append(held)
            if len(self._held) > MAX_HELD:
                oldest = self._held.popleft()
                self.drops.drop(oldest.key, "no clock of the simulator lists it (held too long)")
        return []

    def _on_clock(self, verifier: SensorVerifier, key: str, sample: zenoh.Sample, carried: Any,
                  key_expr: str, attachment: bytes) -> Admitted:
        why, digests = verifier.check_clock(key_expr, sample.payload.to_bytes(), attachment)
        if why is not None:
            self._wanted.set()
            self.drops.drop(key, why)
            return []
        admitted: Admitted = []
        with self._lock:
            self._listed.append(digests)
            waiting: deque[_Held] = deque()
            for held in self._held:
                if held.digest in digests:
                    admitted += self._fresh(verifier, held)
                    continue
                held.clocks += 1
                if held.clocks < CLOCKS_WAITED:
                    waiting.append(held)
                else:
                    self._wanted.set()  # or the simulator restarted with a new key pair
                    self.drops.drop(held.key, "no clock of the simulator lists it")
            self._held = waiting
        admitted.append(carried)
        return admitted

    def _fresh(self, verifier: SensorVerifier, held: _Held) -> Admitted:
        why = verifier.fresh(str(held.sample.key_expr), held.seq)
        if why is None:
            return [held.carried]
        self.drops.drop(held.key, why)
        return []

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
