"""Message authenticity a reader cannot forge: what a schema sends the runtime (reports, motor
commands, requests, iterations done) carries a sequence number and a MAC.

The process's secret nonce (jde_runtime/security/identity.py) used to ride as the attachment of
every
such message, and every reading role (observer, operator, the viewer) saw it: with
Follow-Gradient's password and the nonce read as an observer, a forged MotorCommand reached
the motors 40 times of 40. Now the nonce never leaves the process but in its description,
which only the runtime asks for; it is the key of a keyed BLAKE2b (16 bytes) over the key
expression, an 8-byte sequence number (one counter per key) and the payload. The runtime
checks the MAC with the owner's nonce and accepts each key's sequence numbers only increasing:
a copy of a message seen on the wire replays nothing. A few microseconds per message (the
scan -> command path: benchmarks/e2e_bench.py).
"""

from __future__ import annotations

import hashlib
import hmac
import itertools
import struct
import threading
from dataclasses import dataclass, field

import zenoh

MAC_BYTES = 16
_SEQ = struct.Struct("<Q")


def mac(key: bytes, key_expr: str, seq: bytes, payload: bytes) -> bytes:
    return hashlib.blake2b(key_expr.encode() + b"\0" + seq + payload, digest_size=MAC_BYTES,
                           key=key[:64]).digest()


class Signer:
    """The sender's side: ``attachment(key, payload)`` for each message to the runtime."""

    def __init__(self, secret: str) -> None:
        self._key = secret.encode()
        self._counters: dict[str, itertools.count[int]] = {}
        self._lock = threading.Lock()  # a schema sends from its worker and Zenoh threads

    def attachment(self, key_expr: str, payload: bytes) -> bytes:
        with self._lock:
            counter = self._counters.setdefault(key_expr, itertools.count(1))
            seq = _SEQ.pack(next(counter))
        return seq + mac(self._key, key_expr, seq, payload)


@dataclass
class Signed:
    """A received message with its claimed sequence number and MAC, checked once (a message
    queued for a retry is not a replay of itself)."""

    key_expr: str
    payload: bytes
    attachment: bytes
    verdict: bool | None = field(default=None, compare=False)


def signed(sample: zenoh.Sample) -> Signed:
    attachment = sample.attachment
    return Signed(str(sample.key_expr), sample.payload.to_bytes(),
                  attachment.to_bytes() if attachment is not None else b"")


class Verifier:
    """The runtime's side, per owner: MACs under its nonce, sequence numbers increasing per
    key. Thread-safe (Zenoh's threads, the motor thread and the worker all check)."""

    def __init__(self, secret: str) -> None:
        self._key = secret.encode()
        self._last: dict[str, int] = {}
        self._lock = threading.Lock()

    def check(self, message: Signed) -> bool:
        if message.verdict is not None:
            return message.verdict
        message.verdict = self._check(message)
        return message.verdict

    def _check(self, message: Signed) -> bool:
        raw = message.attachment
        if not self._key or len(raw) != _SEQ.size + MAC_BYTES:
            return False
        seq_bytes, claimed = raw[:_SEQ.size], raw[_SEQ.size:]
        if not hmac.compare_digest(mac(self._key, message.key_expr, seq_bytes,
                                       message.payload), claimed):
            return False
        seq = _SEQ.unpack(seq_bytes)[0]
        with self._lock:
            if seq <= self._last.get(message.key_expr, 0):
                return False  # a replay (or one overtaken by a later one)
            self._last[message.key_expr] = seq
        return True
