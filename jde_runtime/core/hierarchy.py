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
* the motor owner is the ACTIVE actuation schema that has no ACTIVE actuation child — unless
  the robot is *held*: the owner is STALE (awake but its iteration reports stopped), or a
  schema on the owner's line (itself or an ancestor) requires a child that is not alive, awake
  and fresh (safe degradation: no driving on without VFF);
* the operator's wake of a root schema is a standing request: when that schema's process
  restarts, it is woken again with the same parameters (the goal survives the crash); a root
  that was awake when the runtime itself restarted is woken again as it reports (see
  :meth:`Hierarchy.appeared`).
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from jde_runtime.core.states import SchemaKind, SchemaState
from jde_runtime.wire.keys import OPERATOR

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
    requires: tuple[str, ...] = ()  # children without which its subtree may not drive
    stale: bool = False  # awake, alive, but its iteration reports stopped
    restarts: int = 0  # times its process came back after being known
    heard_stamp: float = 0.0  # s schema clock of the latest report (or of the wake)
    heard_wall: float = 0.0  # s time.time() of the same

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
        self.standing: dict[str, dict[str, Any]] = {}  # root → the operator's wake parameters
        self._wake_counter = itertools.count(1)
        self._now = (0.0, 0.0)  # schema clock, wall (see heard_now)

    # --- queries --------------------------------------------------------------------------
    def children(self, parent: str) -> list[SchemaRecord]:
        """Awake schemas whose parent is ``parent`` (OPERATOR for the roots), in wake order."""
        found = [s for s in self.schemas.values() if s.awake and s.parent == parent]
        return sorted(found, key=lambda s: s.woken_order)

    def motor_line(self) -> str | None:
        """The ACTIVE actuation schema with no ACTIVE actuation child, if any (whether or not
        it may drive: see :meth:`motor_owner`)."""
        level = OPERATOR
        owner = None
        while True:
            active = [s for s in self.children(level)
                      if s.kind is SchemaKind.ACTUATION and s.state is SchemaState.ACTIVE]
            if not active:
                return owner
            owner = level = active[0].name

    def held_by(self) -> str:
        """Why the motors are held still although a schema would own them ("" = not held)."""
        owner = self.motor_line()
        if owner is None:
            return ""
        if self.schemas[owner].stale:
            return f"{owner} is STALE"
        name: str | None = owner
        while name:
            record = self.schemas[name]
            # Requirements hold while the schema delegates: once any child of it is awake.
            delegating = bool(self.children(name))
            for child in record.requires if delegating else ():
                needed = self.schemas.get(child)
                if needed is None or not needed.alive:
                    return f"{name} requires {child}, which is DEAD"
                if needed.stale:
                    return f"{name} requires {child}, which is STALE"
                if not needed.awake or needed.parent != name:
                    return f"{name} requires {child}, which is not awake"
            name = record.parent
        return ""

    def motor_owner(self) -> str | None:
        """The schema whose motor commands reach the robot: the motor line, unless held."""
        return None if self.held_by() else self.motor_line()

    # --- events ---------------------------------------------------------------------------
    def appeared(self, name: str, kind: SchemaKind, period: float, params: dict[str, Any],
                 requires: tuple[str, ...] = (), resume: bool = False) -> None:
        """A schema process announced itself (first start or restart): it starts SLEPT.

        Then it is woken again as the operator's root when the operator's standing request
        names it (its process restarted) or when ``resume`` says it is a root that was awake
        under a previous runtime (this runtime restarted): with the standing parameters, or
        else its own current ones."""
        previous = self.schemas.get(name)
        if previous is not None and previous.alive and previous.awake:
            self._sleep_subtree(name, "restarted")
            self._set(previous, SchemaState.SLEPT, "restarted")
        restarts = previous.restarts + 1 if previous is not None else 0
        self.schemas[name] = SchemaRecord(name=name, kind=kind, period=period,
                                          params=dict(params), requires=tuple(requires),
                                          restarts=restarts)
        if not resume:  # a resumed schema is awake: told SLEPT, it would end its run
            self._notify(name, SchemaState.SLEPT, {}, "discovered")
        standing = self.standing.get(name)
        if standing is not None or resume:
            wake = dict(params) if standing is None else dict(standing)
            if standing is None:
                self.standing[name] = wake
            log.warning("resuming %s as the operator left it (%s)", name,
                        "restarted" if previous is not None else "it was awake")
            self._wake(self.schemas[name], OPERATOR, wake,
                       "resumed after a restart" if previous is not None else "resumed")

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
            if requester == OPERATOR:
                self.standing.setdefault(target, {}).update(params)
        elif action == "modulate":
            if not record.awake:
                raise RequestRefused(f"{target} is asleep: wake it to modulate it")
            self._modulate(record, params)
            if requester == OPERATOR:
                self.standing.setdefault(target, {}).update(params)
        elif action == "sleep":
            if requester == OPERATOR:
                self.standing.pop(target, None)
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
        record.heard_stamp, record.heard_wall = stamp, wall
        if record.stale:
            record.stale = False
            log.warning("%s iterates again: no longer STALE", name)
            self._notify(name, record.state, {}, "iterates again")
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

    def check_stale(self, stamp: float, wall: float, periods: float, min_wall: float) -> None:
        """Mark STALE every awake schema that has not reported for ``periods`` of its period
        of schema time (``stamp``) and ``min_wall`` wall seconds (``wall``): alive, but not
        iterating (hung, stopped, cut off). A report clears it."""
        for record in self.schemas.values():
            if not record.alive or not record.awake or record.stale:
                continue
            late = stamp - record.heard_stamp > periods * record.period
            if late and wall - record.heard_wall > min_wall:
                self.mark_stale(record.name, f"no iteration for "
                                f"{stamp - record.heard_stamp:.2f} s of schema time")

    def mark_stale(self, name: str, why: str) -> None:
        """An awake, alive schema does not iterate (hung, cut off): STALE until it reports."""
        record = self.schemas.get(name)
        if record is None or not record.alive or not record.awake or record.stale:
            return
        record.stale = True
        log.warning("%s is STALE: %s", name, why)
        self._notify(name, record.state, {}, "STALE")

    def heard_now(self, stamp: float, wall: float) -> None:
        """The schema clock now (awake schemas count their silence from a wake onwards)."""
        self._now = (stamp, wall)

    # --- internals ------------------------------------------------------------------------
    def _wake(self, record: SchemaRecord, parent: str, params: dict[str, Any],
              reason: str | None = None) -> None:
        if record.awake:
            if params:
                self._modulate(record, params)
            return
        record.params.update(params)
        record.parent = parent
        record.preconditions = False
        record.stale = False
        record.heard_stamp, record.heard_wall = self._now
        record.woken_order = next(self._wake_counter)
        state = (SchemaState.ACTIVE if record.kind is SchemaKind.PERCEPTIVE
                 else SchemaState.CHECKING)
        record.state = state
        self._notify(record.name, state, dict(params),
                     reason or f"woken by {parent or 'operator'}")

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
