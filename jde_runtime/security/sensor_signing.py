"""Sensor data has an owner: the simulator (or the ROS 2 bridge in its place) signs what it
publishes on the clock, laser, pose and collision keys, and every schema checks the signature
against the public key the runtime names for that key.

The ACL lets every session with the simulator's password publish there, and HMACs like
jde_runtime/security/authenticity.py's need a shared key, which every reader would then hold: a
reader that can verify could forge. So the simulator draws an Ed25519 key pair at start; its
public key goes to the runtime only in its describe reply (the runtime accepts that reply only
from the session it names as the simulator, jde_runtime/security/ownership.py), and the runtime
publishes it in its tree (``TreeReply.owners``, which only the runtime role may answer).

One signature per instant: an Ed25519 verification costs a reader 150-190 µs with the GIL
held, and a laser instant carries a pose, a scan and a clock, the clock (which a schema's
iteration waits for) last. So only the clock is signed. A laser, pose or collision sample
carries its 8-byte sequence number (one counter per key); the clock that follows it carries
its own sequence number, the BLAKE2b digests of every sensor sample published since the
previous clock (over the key expression, the sequence number and the payload), and the
signature over the key expression, all that and the clock's payload. A reader holds each
sensor sample until a verified clock lists its digest (jde_runtime/security/sensor_gate.py),
and accepts each key's sequence numbers only increasing, so a copy seen on the wire replays
nothing. With credentials (the secure stack) the simulator signs and a schema drops sensor
samples until the runtime names the key; without (the plain loopback stack, whose threat
model trusts local users) neither signs nor checks.
"""

from __future__ import annotations

import hashlib
import itertools
import struct
import threading
from collections import deque

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric.ed25519 import (
    Ed25519PrivateKey,
    Ed25519PublicKey,
)

from jde_runtime.security.credentials import process_credentials
from jde_runtime.wire.keys import Keys

SIGNATURE_BYTES = 64
DIGEST_BYTES = 32
_SEQ = struct.Struct("<Q")
_COUNT = struct.Struct("<H")
# Sensor samples one clock lists at most (the simulator publishes a few between two clocks; a
# publisher whose clock stalls forgets the oldest, which its readers then drop).
MAX_LISTED = 1024


def sealed_keys(keys: Keys) -> tuple[str, frozenset[str]]:
    """The key whose samples are signed (the clock) and the keys whose samples it lists."""
    return keys.clock, frozenset((keys.laser, keys.pose, keys.collision))


def sample_digest(key_expr: str, seq: bytes, payload: bytes) -> bytes:
    """What a clock lists of one sensor sample."""
    digest = hashlib.blake2b(key_expr.encode() + b"\0" + seq, digest_size=DIGEST_BYTES)
    digest.update(payload)
    return digest.digest()


def _signed_bytes(key_expr: str, body: bytes, payload: bytes) -> bytes:
    return key_expr.encode() + b"\0" + body + payload


def sample_seq(attachment: bytes) -> bytes | None:
    """A sensor sample's sequence number (its whole attachment), None if it has none."""
    return attachment if len(attachment) == _SEQ.size else None


class SensorSigner:
    """The publisher's side: a fresh key pair per process; ``attachment(key, payload)`` for
    every sample it publishes (None for the keys nobody checks)."""

    def __init__(self, keys: Keys) -> None:
        self._key = Ed25519PrivateKey.generate()
        self.public_key = self._key.public_key().public_bytes_raw().hex()
        self._clock, self._listed_keys = sealed_keys(keys)
        self._counters: dict[str, itertools.count[int]] = {}
        self._pending: deque[bytes] = deque(maxlen=MAX_LISTED)
        self._lock = threading.Lock()  # the publishing threads (e.g. the bridge's callbacks)

    def attachment(self, key_expr: str, payload: bytes) -> bytes | None:
        if key_expr != self._clock and key_expr not in self._listed_keys:
            return None
        with self._lock:
            seq = _SEQ.pack(next(self._counters.setdefault(key_expr, itertools.count(1))))
            if key_expr != self._clock:
                self._pending.append(sample_digest(key_expr, seq, payload))
                return seq
            listed = b"".join(self._pending)
            body = seq + _COUNT.pack(len(self._pending)) + listed
            self._pending.clear()
        return body + self._key.sign(_signed_bytes(key_expr, body, payload))


def sensor_signer(keys: Keys) -> SensorSigner | None:
    """The simulator's signer in the secure stack (a process with credentials, whose schemas
    drop unsigned sensor data: sensor_gate.py); None on the plain loopback stack, whose
    schemas check nothing, so that no signature is computed on the motor path for nobody."""
    return SensorSigner(keys) if process_credentials()[0] is not None else None


class SensorVerifier:
    """The reader's side for one public key: a clock's signature, and sequence numbers
    increasing per key. Thread-safe (a reader may have a Zenoh thread per subscriber)."""

    def __init__(self, public_key_hex: str) -> None:
        self._key = Ed25519PublicKey.from_public_bytes(bytes.fromhex(public_key_hex))
        self._last: dict[str, int] = {}
        self._lock = threading.Lock()

    def check_clock(self, key_expr: str, payload: bytes,
                    attachment: bytes) -> tuple[str | None, frozenset[bytes]]:
        """(None, the digests it lists) if the clock is genuine, else (why not, nothing)."""
        head = _SEQ.size + _COUNT.size
        count = _COUNT.unpack_from(attachment, _SEQ.size)[0] if len(attachment) >= head else -1
        if len(attachment) != head + count * DIGEST_BYTES + SIGNATURE_BYTES:
            return "no signature of the simulator", frozenset()
        body, signature = attachment[:-SIGNATURE_BYTES], attachment[-SIGNATURE_BYTES:]
        try:
            self._key.verify(signature, _signed_bytes(key_expr, body, payload))
        except InvalidSignature:
            return "not signed by the simulator the runtime names", frozenset()
        why = self.fresh(key_expr, body[:_SEQ.size])
        if why is not None:
            return why, frozenset()
        return None, frozenset(body[i:i + DIGEST_BYTES]
                               for i in range(head, len(body), DIGEST_BYTES))

    def fresh(self, key_expr: str, seq_bytes: bytes) -> str | None:
        """None, recording it, if ``seq_bytes`` comes after every number seen on the key."""
        seq = _SEQ.unpack(seq_bytes)[0]
        with self._lock:
            if seq <= self._last.get(key_expr, 0):
                return f"a replay (sequence number {seq})"
            self._last[key_expr] = seq
        return None
