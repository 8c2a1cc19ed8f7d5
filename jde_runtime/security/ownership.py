"""The runtime's side of process identity (see :mod:`jde_runtime.security.identity`): describe every
process answering under a name, keep the first as the owner, refuse the others, check what
messages and requests claim, and publish who owns each service.

Used by :class:`jde_runtime.transport.runtime_service.RuntimeService` from its worker thread
(``describe``,
``settle``, ``refuse``, ``check_policy``) and from Zenoh callbacks (``genuine`` reads only).
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import zenoh

from jde_runtime.config import declarations
from jde_runtime.core.hierarchy import RequestRefused
from jde_runtime.security.authenticity import Signed
from jde_runtime.security.credentials import process_credentials
from jde_runtime.security.identity import (
    Claim,
    Owner,
    Owners,
    SchemaRefusal,
    ServiceDescription,
    candidate,
    replier_zid,
)
from jde_runtime.security.sensor_signing import SensorVerifier
from jde_runtime.security.vouching import VouchRegistry
from jde_runtime.transport.query import valid_replies
from jde_runtime.wire.codec import DropCounter
from jde_runtime.wire.keys import NAME_PATTERN, OPERATOR, Keys
from jde_runtime.wire.runtime_messages import ActivationRequest, SchemaDescription, ServiceOwner

log = logging.getLogger("jde.runtime")
SIM = "sim"  # the simulator's name among the services


class Ownership:
    """Owners of the schema names and of the simulator, and the refusals counted so far."""

    def __init__(self, session: zenoh.Session, keys: Keys, drops: DropCounter,
                 publish: Callable[[str, bytes], None]) -> None:
        self._session = session
        self._keys = keys
        self._drops = drops
        self._publish = publish
        self.schemas = Owners()
        self.services = Owners()
        self.refused = DropCounter(log, what="message refused for its sender's identity")
        # The supervisor's one-time token per launch (jde_runtime/security/vouching.py).
        self._vouches = VouchRegistry.from_environment()
        self.refusals = 0
        # The clock the runtime reads (the command lease runs on it) is checked as schemas
        # check it (jde_runtime/security/sensor_gate.py): in the secure stack, signed by the
        # simulator.
        self._check_clock = process_credentials()[0] is not None
        self._clock_verifiers: dict[str, SensorVerifier] = {}  # by public key
        self.forged = DropCounter(log, what="sensor sample")

    @property
    def total(self) -> int:
        return self.refused.total + self.refusals

    def genuine(self, name: str, message: Signed) -> bool:
        return self.schemas.genuine(name, message)

    # --- schemas ------------------------------------------------------------------------------
    def describe(self, name: str, timeout: float) -> list[Owner]:
        """Every process answering under ``name`` (all replies, not only the latest)."""
        key = self._keys.schema_describe(name)
        found = []
        for reply, description in valid_replies(self._session, key, SchemaDescription, timeout,
                                                self._drops):
            zid = replier_zid(reply)
            if description.name != name:
                continue
            if description.zid and description.zid != zid:
                log.warning("a describe reply of %s claims session %s but came from %s",
                            name, description.zid, zid)
            found.append(candidate(description, zid, self._vouches.vouches(
                name, description.voucher, description.instance)))
        return found

    def settle(self, name: str, candidates: list[Owner]) -> Claim:
        """The first process to describe itself under ``name`` owns it; refuse the others."""
        claim = self.schemas.claim(name, candidates, vouched_only=self._vouches.manages(name))
        if claim.replaced is not None and claim.owner is not None:
            log.warning("schema %s: %s takes the name from %s, %s", name, claim.owner.label(),
                        claim.replaced.label(), "which did not answer (dead)"
                        if claim.replaced.vouched else "which the supervisor did not start")
        for impostor in claim.impostors:
            self.refuse(name, impostor, claim.owner)
        return claim

    def ended(self) -> list[str]:
        """The names whose vouched owner's launch has ended (the supervisor saw its process
        exit), released: the process is gone whoever still holds the name's liveliness token."""
        gone = [owner.name for owner in self.schemas.all() if owner.vouched
                and owner.description is not None
                and self._vouches.ended(owner.name, owner.description.voucher)]
        for name in gone:
            log.warning("schema %s is gone (the supervisor saw its process end)", name)
            self.schemas.release(name)
        return gone

    def refuse(self, name: str, impostor: Owner, owner: Owner | None) -> None:
        """Log a process under a name another one owns, and tell it to exit."""
        self.refusals += 1
        holder = owner.label() if owner is not None else "another process"
        reason = f"schema name {name} is owned by {holder}"
        log.error("IMPOSTOR refused: a second process under the live schema name %s, %s; "
                  "%s. Its reports, motor commands and requests are ignored.", name,
                  impostor.label(), reason)
        self._publish(self._keys.schema_refused(name),
                      SchemaRefusal(name=name, instance=impostor.instance,
                                    reason=reason).encode())

    def check_policy(self, request: ActivationRequest) -> None:
        """RequestRefused unless the target's declaration allows it (roots, modulation)."""
        owner = self.schemas.get(request.target)
        description = owner.description if owner is not None else None
        if description is None:
            return
        if request.requester == OPERATOR and not description.operator_root:
            raise RequestRefused(f"{request.target} is not a root schema: the operator may "
                                 "only wake, sleep or modulate roots")
        problems = declarations.refusals(description.modulatable, request.params)
        if problems:
            raise RequestRefused("; ".join(problems.values()))

    def arbitration_reply_ok(self, parent: str, reply: zenoh.Reply) -> bool:
        """Whether an arbitration reply comes from the parent's own session."""
        owner, zid = self.schemas.get(parent), replier_zid(reply)
        if owner is not None and zid == owner.zid:
            return True
        self.refused.drop(self._keys.schema_arbitrate(parent),
                          f"an arbitration reply from session {zid or '?'}, not from "
                          f"{parent}'s ({owner.zid if owner else 'unknown'})")
        return False

    # --- the simulator ------------------------------------------------------------------------
    def sim_changed(self, alive: bool) -> None:
        if not alive:
            self.services.release(SIM)
            return
        key = self._keys.sim_describe
        found = []
        for reply, description in valid_replies(self._session, key, ServiceDescription, 1.0,
                                                self._drops):
            found.append(Owner(name=SIM, zid=replier_zid(reply), instance=description.instance,
                               pid=description.pid, host=description.host,
                               started=description.started,
                               public_key=description.public_key))
        claim = self.services.claim(SIM, found)
        if claim.new and claim.owner is not None:
            log.info("simulator %s serves the map", claim.owner.label())
        for impostor in claim.impostors:
            self.refusals += 1
            log.error("IMPOSTOR: a second simulator, %s; the map is %s's", impostor.label(),
                      claim.owner.label() if claim.owner else "?")

    def clock_genuine(self, sample: zenoh.Sample) -> bool:
        """Whether a clock sample is the simulator's: signed under the public key of the
        simulator the runtime knows (every sample on the plain loopback stack)."""
        if not self._check_clock:
            return True
        sim = self.services.get(SIM)
        why = "no simulator known yet"
        if sim is not None and sim.public_key:
            verifier = self._clock_verifiers.get(sim.public_key)
            if verifier is None:
                verifier = self._clock_verifiers[sim.public_key] = SensorVerifier(
                    sim.public_key)
            attachment = sample.attachment
            # The sensor samples it lists are not the runtime's: it reads the clock only.
            why, _ = verifier.check_clock(str(sample.key_expr), sample.payload.to_bytes(),
                                          attachment.to_bytes() if attachment is not None
                                          else b"")
            if why is None:
                return True
        self.forged.drop(str(sample.key_expr), why)
        return False

    # --- the table schemas check replies against -----------------------------------------------
    def service_owners(self) -> list[ServiceOwner]:
        """Which session may answer each service key (schemas check the map and field)."""
        keys, owners = self._keys, []
        for process in self.schemas.all():
            served = [keys.schema_describe(process.name), keys.schema_arbitrate(process.name),
                      keys.schema_trace(process.name)]
            stimuli = process.description.stimuli if process.description else []
            served += [keys.stimulus(s) for s in stimuli if NAME_PATTERN.match(s)]
            owners += [ServiceOwner(key=key, zid=process.zid, name=process.name)
                       for key in served]
        sim = self.services.get(SIM)
        if sim is not None:
            owners += [ServiceOwner(key=key, zid=sim.zid, name=SIM)
                       for key in (keys.map, keys.sim_control, keys.sim_describe)]
            # schemas check its sensor data (jde_runtime/security/sensor_gate.py)
            if sim.public_key:
                owners += [ServiceOwner(key=key, zid=sim.zid, name=SIM,
                                        public_key=sim.public_key)
                           for key in (keys.clock, keys.laser, keys.pose, keys.collision)]
        return owners
