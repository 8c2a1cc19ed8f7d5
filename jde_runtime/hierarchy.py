"""The schema hierarchy and JDE action selection, independent of any transport.

The runtime service feeds this object with what it hears (a schema appeared or died, an
activation request, an iteration report) and it decides states. Each decision reaches the
outside world through two callables given at construction:

* ``notify(name, state, params, reason)`` — a schema's state (or its modulation) changed:
  the service commands the schema process and publishes the change;
* ``arbitrate(parent, ready, awake) -> winner | None`` — ask a parent to pick among its
  actuation children when zero or several of them are READY.

Rules (paper, sections 2.2-2.3):

* a parent wakes a child: SLEPT → CHECKING (actuation) or ACTIVE (perceptive);
* an awake actuation child whose preconditions hold is READY, else CHECKING;
* per level (the awake actuation children of one parent) at most one is ACTIVE: the only
  READY one, or the parent's choice when zero or several are READY. Selection re-runs at
  every report of a child of that level;
* only ACTIVE schemas (or the operator, for root schemas) may wake, sleep or modulate, and only
  their own children; when a schema stops being ACTIVE or goes to sleep its whole subtree
  sleeps;
* the motor owner is the ACTIVE actuation schema that has no ACTIVE actuation child.
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from jde_runtime.protocol import OPERATOR
from jde_runtime.states import SchemaKind, SchemaState

log = logging.getLogger("jde.runtime")

Notify = Callable[[str, SchemaState, dict[str, Any], str], None]
Arbitrate = Callable[[str, list[str], list[str]], "str | None"]


class RequestRefused(ValueError):
    """An activation request that the hierarchy rules do not allow."""


@dataclass
class SchemaRecord:
    """What the runtime knows of one schema process."""

    name: str
    kind: SchemaKind
    period: float
    params: dict[str, Any] = field(default_factory=dict)
    state: SchemaState = SchemaState.SLEPT
    parent: str | None = None  # None while SLEPT; OPERATOR ("") for a root schema
    alive: bool = True
    preconditions: bool = False
    iterations: int = 0
    last_stamp: float = -1.0
    last_wall: float = -1.0
    last_duration: float = 0.0
    woken_order: int = 0  # tie-break among READY root schemas: the earliest woken wins

    @property
    def awake(self) -> bool:
        return self.state is not SchemaState.SLEPT


class Hierarchy:
    """States, parents and action selection of every known schema. Not thread-safe: the
    service calls it from one worker thread."""

    def __init__(self, notify: Notify, arbitrate: Arbitrate) -> None:
        self._notify = notify
        self._arbitrate = arbitrate
        self.schemas: dict[str, SchemaRecord] = {}
        self._wake_counter = itertools.count(1)

    # --- queries --------------------------------------------------------------------------
    def children(self, parent: str) -> list[SchemaRecord]:
        """Awake schemas whose parent is ``parent`` (OPERATOR for the roots), in wake order."""
        found = [s for s in self.schemas.values() if s.awake and s.parent == parent]
        return sorted(found, key=lambda s: s.woken_order)

    def motor_owner(self) -> str | None:
        """The ACTIVE actuation schema with no ACTIVE actuation child, if any."""
        level = OPERATOR
        owner = None
        while True:
            active = [s for s in self.children(level)
                      if s.kind is SchemaKind.ACTUATION and s.state is SchemaState.ACTIVE]
            if not active:
                return owner
            owner = level = active[0].name

    # --- events ---------------------------------------------------------------------------
    def appeared(self, name: str, kind: SchemaKind, period: float,
                 params: dict[str, Any]) -> None:
        """A schema process announced itself (first start or restart): it starts SLEPT."""
        previous = self.schemas.get(name)
        if previous is not None and previous.alive and previous.awake:
            self._sleep_subtree(name, "restarted")
            self._set(previous, SchemaState.SLEPT, "restarted")
        self.schemas[name] = SchemaRecord(name=name, kind=kind, period=period,
                                          params=dict(params))
        self._notify(name, SchemaState.SLEPT, {}, "discovered")

    def died(self, name: str) -> None:
        """A schema process vanished: it and its subtree sleep, its level re-selects."""
        record = self.schemas.get(name)
        if record is None or not record.alive:
            return
        record.alive = False
        parent = record.parent
        self._sleep_subtree(name, f"parent {name} died")
        was_awake = record.awake
        record.state = SchemaState.SLEPT
        record.parent = None
        record.preconditions = False
        self._notify(name, SchemaState.SLEPT, {}, "dead")
        if was_awake and parent is not None and record.kind is SchemaKind.ACTUATION:
            self._select(parent)

    def request(self, requester: str, target: str, action: str,
                params: dict[str, Any]) -> None:
        """A wake / sleep / modulate request; raises RequestRefused when not allowed."""
        record = self.schemas.get(target)
        if record is None or not record.alive:
            raise RequestRefused(f"unknown or dead schema {target!r}")
        if target == requester:
            raise RequestRefused(f"{target} cannot {action} itself")
        if requester != OPERATOR:
            parent = self.schemas.get(requester)
            if parent is None or parent.state is not SchemaState.ACTIVE:
                raise RequestRefused(f"{requester} is not ACTIVE: it cannot {action} {target}")
            if parent.kind is not SchemaKind.ACTUATION:
                raise RequestRefused(f"{requester} is perceptive: it has no children")
        if record.awake and record.parent != requester:
            owner = record.parent or "the operator"
            raise RequestRefused(f"{target} belongs to {owner}, not to {requester or 'operator'}")
        if action == "wake":
            self._wake(record, requester, params)
        elif action == "modulate":
            if not record.awake:
                raise RequestRefused(f"{target} is asleep: wake it to modulate it")
            self._modulate(record, params)
        elif action == "sleep":
            if record.awake:
                self._sleep_subtree(target, f"{target} put to sleep")
                self._set(record, SchemaState.SLEPT, f"slept by {requester or 'operator'}")
                record.parent = None
                if record.kind is SchemaKind.ACTUATION:
                    self._select(requester)
        else:
            raise RequestRefused(f"unknown action {action!r}")

    def report(self, name: str, *, preconditions: bool, stamp: float, wall: float,
               duration: float, reported_state: SchemaState) -> None:
        """An iteration report: refresh the schema's preconditions and re-run its level."""
        record = self.schemas.get(name)
        if record is None or not record.alive:
            return
        record.iterations += 1
        record.last_stamp, record.last_wall, record.last_duration = stamp, wall, duration
        if not record.awake:
            if reported_state is not SchemaState.SLEPT:
                self._notify(name, SchemaState.SLEPT, {}, "not woken")
            return
        if record.kind is SchemaKind.PERCEPTIVE:
            return
        record.preconditions = preconditions
        if record.state is not SchemaState.ACTIVE:
            wanted = SchemaState.READY if preconditions else SchemaState.CHECKING
            if wanted is not record.state:
                self._set(record, wanted, "preconditions hold" if preconditions
                          else "preconditions do not hold")
        assert record.parent is not None
        self._select(record.parent)

    # --- internals ------------------------------------------------------------------------
    def _wake(self, record: SchemaRecord, parent: str, params: dict[str, Any]) -> None:
        if record.awake:
            if params:
                self._modulate(record, params)
            return
        record.params.update(params)
        record.parent = parent
        record.preconditions = False
        record.woken_order = next(self._wake_counter)
        state = (SchemaState.ACTIVE if record.kind is SchemaKind.PERCEPTIVE
                 else SchemaState.CHECKING)
        record.state = state
        self._notify(record.name, state, dict(params), f"woken by {parent or 'operator'}")

    def _modulate(self, record: SchemaRecord, params: dict[str, Any]) -> None:
        record.params.update(params)
        self._notify(record.name, record.state, dict(params), "modulated")

    def _set(self, record: SchemaRecord, state: SchemaState, reason: str) -> None:
        if record.state is state:
            return
        record.state = state
        self._notify(record.name, state, {}, reason)

    def _sleep_subtree(self, name: str, reason: str) -> None:
        for child in self.children(name):
            self._sleep_subtree(child.name, reason)
            child.state = SchemaState.SLEPT
            child.parent = None
            child.preconditions = False
            self._notify(child.name, SchemaState.SLEPT, {}, reason)

    def _select(self, parent: str) -> None:
        """Winner-takes-all among the awake actuation children of ``parent``."""
        if parent != OPERATOR:
            owner = self.schemas.get(parent)
            if owner is None or not owner.alive or owner.state is not SchemaState.ACTIVE:
                return
        level = [s for s in self.children(parent) if s.kind is SchemaKind.ACTUATION]
        if not level:
            return
        ready = [s.name for s in level if s.preconditions]
        if len(ready) == 1:
            winner: str | None = ready[0]
        elif parent == OPERATOR:
            winner = ready[0] if ready else None
        else:
            winner = self._arbitrate(parent, ready, [s.name for s in level])
            if winner is not None and winner not in {s.name for s in level}:
                log.warning("arbitration of %s chose %r, which is not one of its awake "
                            "children %s: ignored", parent, winner, [s.name for s in level])
                winner = None
        for record in level:
            if record.state is SchemaState.ACTIVE and record.name != winner:
                self._sleep_subtree(record.name, f"{record.name} lost control")
                fallback = SchemaState.READY if record.preconditions else SchemaState.CHECKING
                self._set(record, fallback, f"{winner or 'nobody'} won the selection")
        if winner is not None:
            self._set(self.schemas[winner], SchemaState.ACTIVE,
                      "only READY sibling" if len(ready) == 1 else f"chosen by {parent}")
