"""Sensor data has an owner: the simulator (or the ROS 2 bridge in its place) signs what it
publishes on the clock, laser, pose and collision keys, and every schema checks the signature
against the public key the runtime names for that key.

The ACL lets every session with the simulator's password publish there, and HMACs like
jde_runtime/security/authenticity.py's need a shared key, which every reader would then hold: a
reader
that can verify could forge. So the simulator draws an Ed25519 key pair at start; its public
key goes to the runtime only in its describe reply (the runtime accepts that reply only from
the session it names as the simulator, jde_runtime/security/ownership.py), and the runtime
publishes it
in its tree (``TreeReply.owners``, which only the runtime role may answer). The attachment is
an 8-byte sequence number (one counter per key) and the signature over the key expression,
the sequence number and the payload; a schema accepts each key's numbers only increasing, so a
copy seen on the wire replays nothing. With credentials (the secure stack) the simulator
signs and a schema drops sensor samples until the runtime names the key; without (the plain
loopback stack, whose threat model trusts local users) neither signs nor checks.
"""

from __future__ import annotations

import itertools
import struct
import threading

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric.ed25519 import (
    Ed25519PrivateKey,
    Ed25519PublicKey,
)

from jde_runtime.security.credentials import process_credentials

SIGNATURE_BYTES = 64
_SEQ = struct.Struct("<Q")
ATTACHMENT_BYTES = _SEQ.size + SIGNATURE_BYTES


def _signed_bytes(key_expr: str, seq: bytes, payload: bytes) -> bytes:
    return key_expr.encode() + b"\0" + seq + payload


class SensorSigner:
    """The publisher's side: a fresh key pair per process, ``attachment(key, payload)``."""

    def __init__(self) -> None:
        self._key = Ed25519PrivateKey.generate()
        self.public_key = self._key.public_key().public_bytes_raw().hex()
        self._counters: dict[str, itertools.count[int]] = {}
        self._lock = threading.Lock()  # the simulation thread and the query thread publish

    def attachment(self, key_expr: str, payload: bytes) -> bytes:
        with self._lock:
            seq = _SEQ.pack(next(self._counters.setdefault(key_expr, itertools.count(1))))
        return seq + self._key.sign(_signed_bytes(key_expr, seq, payload))


def sensor_signer() -> SensorSigner | None:
    """The simulator's signer in the secure stack (a process with credentials, whose schemas
    drop unsigned sensor data: sensor_gate.py); None on the plain loopback stack, whose
    schemas check nothing, so that no signature is computed on the motor path for nobody."""
    return SensorSigner() if process_credentials()[0] is not None else None


class SensorVerifier:
    """The reader's side for one public key: signatures valid, sequence numbers increasing
    per key. Thread-safe (each subscriber has its own Zenoh thread)."""

    def __init__(self, public_key_hex: str) -> None:
        self._key = Ed25519PublicKey.from_public_bytes(bytes.fromhex(public_key_hex))
        self._last: dict[str, int] = {}
        self._lock = threading.Lock()

    def check(self, key_expr: str, payload: bytes, attachment: bytes) -> str | None:
        """None if genuine, else why not."""
        if len(attachment) != ATTACHMENT_BYTES:
            return "no signature of the simulator"
        seq_bytes, signature = attachment[:_SEQ.size], attachment[_SEQ.size:]
        try:
            self._key.verify(signature, _signed_bytes(key_expr, seq_bytes, payload))
        except InvalidSignature:
            return "not signed by the simulator the runtime names"
        seq = _SEQ.unpack(seq_bytes)[0]
        with self._lock:
            if seq <= self._last.get(key_expr, 0):
                return f"a replay (sequence number {seq})"
            self._last[key_expr] = seq
        return None
