"""Identity beyond the key name: which *process* owns a schema name or a service.

The ACL says which role may use a key; two processes with the same role (a second copy started
by mistake, or an attacker holding that role's password) still look alike, and Zenoh liveliness
cannot tell them apart (a second token on a live key produces no event). So:

* every schema process draws a public ``instance`` id and a secret ``nonce`` at start; its
  description (answered only to the runtime's describe query) carries both, with its pid, host,
  Zenoh session id and start time; the nonce keys the MAC of its reports, motor commands and
  activation requests (jde_runtime/security/authenticity.py), and it announces itself with a
  :class:`SchemaHello`;
* the runtime (:class:`Owners`) keeps the *first* process that described itself under a name
  as its owner until that name's liveliness token goes; a later one is logged, told to exit
  (:class:`SchemaRefusal`), and its reports, motors and requests are ignored (wrong MAC);
* a reply names the session that sent it (``Reply.replier_id``), and the router refuses a
  second session with the zid of a connected one: the runtime accepts arbitration replies only
  from the owner's session, and publishes the owner of every service in its tree
  (``TreeReply.owners``) so schemas accept map and field replies only from them
  (:class:`ReplyGate`).
"""

from __future__ import annotations

import logging
import os
import secrets
import socket
import threading
import time
from dataclasses import dataclass, field

import zenoh

from jde_runtime.security.authenticity import Signed, Verifier
from jde_runtime.transport.query import valid_replies
from jde_runtime.wire.codec import Message, checked_field
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import SchemaDescription, TreeReply

TABLE_REFRESH_S = 1.0  # s, wall: a ReplyGate asks the runtime at most this often


@dataclass(frozen=True)
class ProcessAnnouncement(Message):
    """Which process speaks under ``name``: its public ``instance`` id, pid and host."""

    name: str
    instance: str = checked_field(max_len=64)
    pid: int = checked_field(0, low=0)
    host: str = ""


@dataclass(frozen=True)
class SchemaHello(ProcessAnnouncement):
    """Schema → runtime at start: "describe me" (reveals a second process under a live name)."""


@dataclass(frozen=True)
class SchemaRefusal(Message):
    """Runtime → schema: the process ``instance`` does not own ``name`` and must exit."""

    name: str
    instance: str = checked_field(max_len=64)
    reason: str = checked_field("", max_len=1000)


@dataclass(frozen=True)
class ServiceDescription(ProcessAnnouncement):
    """A non-schema service (the simulator) describing its process to the runtime."""

    started: float = checked_field(0.0, low=0.0)  # s, time.time() at process start
    public_key: str = checked_field("", max_len=64)  # its sensor data's (sensor_signing.py)


@dataclass(frozen=True)
class ProcessIdentity:
    """This process: a public instance id and a secret nonce, drawn at start."""

    instance: str = field(default_factory=lambda: secrets.token_hex(6))
    nonce: str = field(default_factory=lambda: secrets.token_hex(16))
    pid: int = field(default_factory=os.getpid)
    host: str = field(default_factory=lambda: socket.gethostname()[:200])
    started: float = field(default_factory=time.time)


def replier_zid(reply: zenoh.Reply) -> str:
    """The Zenoh session id of the process that sent ``reply`` ("" when unknown)."""
    replier = reply.replier_id
    return str(replier.zid) if replier is not None else ""


@dataclass(frozen=True)
class Owner:
    """The process that owns a name."""

    name: str
    zid: str
    instance: str
    nonce: str = ""
    pid: int = 0
    host: str = ""
    started: float = 0.0
    description: SchemaDescription | None = None
    vouched: bool = False  # started by the supervisor (jde_runtime/security/vouching.py)
    public_key: str = ""  # the simulator's: its sensor data's signatures (sensor_signing.py)
    verifier: Verifier | None = field(default=None, compare=False)  # its messages' MACs

    def label(self) -> str:
        return f"pid {self.pid} on {self.host or '?'} (instance {self.instance}, zid {self.zid})"


@dataclass(frozen=True)
class Claim:
    """The outcome of a describe round: who owns the name, whether it is new, who is refused."""

    owner: Owner | None
    new: bool
    impostors: list[Owner]
    replaced: Owner | None = None  # the previous owner, displaced by a vouched process


class Owners:
    """First owner wins, until :meth:`release` (its liveliness token went) or a vouched process
    (the supervisor's: jde_runtime/security/vouching.py) takes the name from an owner that is not
    vouched or did not answer this describe round (it died: its restart). Thread-safe: the
    runtime's worker writes, Zenoh callbacks and the motor thread read."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._owners: dict[str, Owner] = {}

    def claim(self, name: str, candidates: list[Owner], vouched_only: bool = False) -> Claim:
        """Who owns ``name`` after a describe round; ``vouched_only``: a supervisor vouches
        for this stack's processes, so an unvouched one never owns a name (it is refused)."""
        vouched = [c for c in candidates if c.vouched]
        with self._lock:
            current, replaced = self._owners.get(name), None
            if current is not None and vouched and all(
                    c.instance != current.instance for c in vouched):
                answered = any(c.instance == current.instance and c.zid == current.zid
                               for c in candidates)
                if not current.vouched or not answered:
                    replaced, current = current, None
            eligible = vouched if vouched or vouched_only else candidates
            if current is None and eligible:
                ordered = sorted(eligible, key=lambda c: (c.started, c.instance))
                current = self._owners[name] = ordered[0]
                new = True
            else:
                new = False
            impostors = [c for c in candidates
                         if (current is not None or vouched_only)
                         and (current is None or c.instance != current.instance)]
            return Claim(current, new, impostors, replaced)

    def release(self, name: str) -> Owner | None:
        with self._lock:
            return self._owners.pop(name, None)

    def get(self, name: str) -> Owner | None:
        with self._lock:
            return self._owners.get(name)

    def genuine(self, name: str, message: Signed) -> bool:
        """Whether ``message`` really comes from ``name``'s owner, and is no replay."""
        with self._lock:
            owner = self._owners.get(name)
        return owner is not None and owner.verifier is not None and owner.verifier.check(message)

    def all(self) -> list[Owner]:
        with self._lock:
            return list(self._owners.values())


def candidate(description: SchemaDescription, zid: str, vouched: bool = False) -> Owner:
    """An Owner candidate from a describe reply; the zid is the replier's, not the claimed."""
    return Owner(name=description.name, zid=zid, instance=description.instance,
                 nonce=description.nonce, pid=description.pid, host=description.host,
                 started=description.started, description=description, vouched=vouched,
                 verifier=Verifier(description.nonce))


class ReplyGate:
    """Accepts a reply on a service key only from the session the runtime names as that
    service's owner (``TreeReply.owners``). Keys the runtime names no owner for are open (a
    stack without a runtime, or a key that is nobody's service)."""

    def __init__(self, session: zenoh.Session, keys: Keys, log: logging.Logger) -> None:
        self._session = session
        self._keys = keys
        self._log = log
        self._table: dict[str, str] = {}
        self._fetched = -float("inf")
        self.rejected = 0

    def accept(self, key: str, reply: zenoh.Reply) -> bool:
        zid = replier_zid(reply)
        expected = self._table.get(key)
        if expected != zid and self._refresh():
            expected = self._table.get(key)
        if expected is None or expected == zid:
            return True
        self.rejected += 1
        self._log.warning("ignored a reply on %s from session %s: the runtime names %s as "
                          "its owner", key, zid or "?", expected)
        return False

    def _refresh(self) -> bool:
        now = time.monotonic()
        if now - self._fetched < TABLE_REFRESH_S:
            return False
        self._fetched = now
        for _, tree in valid_replies(self._session, self._keys.tree, TreeReply, 1.0):
            self._table = {owner.key: owner.zid for owner in tree.owners}
            return True
        return False
