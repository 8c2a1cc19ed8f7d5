"""The schema base class: what a schema author writes, and what the framework promises.

A schema is a small iterative unit (paper, section 2.1). Subclasses set ``kind`` and
``node`` (the section of ``params.yaml`` holding their parameters, among them ``period``
in seconds of sim time) and override some hooks. The framework (:mod:`jde_runtime.transport.host`)
owns the loop and calls the hooks from ONE thread, never concurrently, except
:meth:`Schema.arbitrate`, which it calls from a transport thread as soon as the runtime asks.

Per state:

* SLEPT: no hook runs except ``setup`` (once, at start) and ``on_modulate``.
* awake (CHECKING, READY, ACTIVE; perceptive schemas are only ever ACTIVE): every
  ``period`` seconds of sim time, ``preconditions()`` (actuation schemas) then ``iterate()``
  (and also as an input subscribed with ``iterate_on_arrival`` arrives).
* Only while ACTIVE do ``ctx.command_motors`` and ``ctx.wake/sleep/modulate`` take effect;
  otherwise they are dropped and return False. The runtime enforces the same rule.

Hooks never touch Zenoh: everything goes through ``self.ctx`` (a :class:`SchemaContext`),
so a schema can be tested with a fake context.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from typing import Any, ClassVar, Generic, Protocol, TypeVar

from jde_runtime.core.states import SchemaKind, SchemaState
from jde_runtime.wire.codec import Message
from jde_runtime.wire.keys import Keys

M = TypeVar("M", bound=Message)


class Subscription(Generic[M]):
    """What a schema reads of one subscription: the latest valid message (None before the
    first), how many arrived, and — when subscribed with ``history=N`` — the last N messages
    not read yet (:meth:`drain`). Filled from a transport thread; read from the schema's."""

    def __init__(self, history: int = 0) -> None:
        self.value: M | None = None
        self.count = 0
        self.wall_time = 0.0  # time.time() of the latest message
        self._unread: deque[M] | None = deque(maxlen=history) if history > 0 else None

    def receive(self, message: M) -> None:
        self.value = message
        self.count += 1
        self.wall_time = time.time()
        if self._unread is not None:
            self._unread.append(message)

    def drain(self) -> list[M]:
        """The messages received since the last drain, oldest first (history subscriptions)."""
        if self._unread is None:
            raise RuntimeError("drain() needs a subscription made with history > 0")
        drained = []
        while self._unread:
            drained.append(self._unread.popleft())
        return drained


class SchemaContext(Protocol):
    """Everything a schema may do to the outside world."""

    name: str
    log: logging.Logger
    keys: Keys

    @property
    def state(self) -> SchemaState: ...

    @property
    def active(self) -> bool: ...

    def now(self) -> float:
        """Seconds of the schema clock (sim time when a simulator runs)."""

    def subscribe(self, key: str, message_type: type[M], history: int = 0,
                  iterate_on_arrival: bool = False) -> Subscription[M]:
        """Keep the latest valid ``message_type`` published on ``key`` (and, with
        ``history``, up to that many unread ones for :meth:`Subscription.drain`). With
        ``iterate_on_arrival`` each message makes the awake schema iterate as it arrives, as
        well as on its period (not in lockstep: see ``HostedSchema.arrived``)."""

    def query(self, key: str, message_type: type[M], payload: Message | None = None,
              timeout: float = 2.0) -> M | None:
        """Ask a queryable and return its first valid reply, or None."""

    def publish(self, key: str, message: Message) -> None:
        """Publish an output (a status or a stimulus) on ``key``."""

    def serve(self, key: str, reply: Any) -> None:
        """Answer queries on ``key`` with ``reply()`` (a callable returning a Message or
        None); it runs on the schema thread between iterations."""

    def command_motors(self, v: float, w: float, stamp: float = 0.0, seq: int = 0) -> bool:
        """Send V (m/s) and W (rad/s) to the runtime's motor gate; True if sent (ACTIVE)."""

    def wake(self, child: str, **params: Any) -> bool:
        """Ask the runtime to wake ``child`` (SLEPT → CHECKING/ACTIVE) with ``params``."""

    def sleep(self, child: str) -> bool:
        """Ask the runtime to put ``child`` and its subtree to sleep."""

    def modulate(self, child: str, **params: Any) -> bool:
        """Send new modulation parameters to an awake ``child``."""

    def child_state(self, child: str) -> SchemaState:
        """The last state the runtime published for ``child`` (SLEPT if never heard)."""


class Schema:
    """Base class of every JDE schema. Override the hooks you need."""

    kind: ClassVar[SchemaKind] = SchemaKind.ACTUATION
    node: ClassVar[str] = ""
    """Section of params.yaml with this schema's parameters (``period`` among them)."""

    def __init__(self, ctx: SchemaContext, params: dict[str, Any]) -> None:
        self.ctx = ctx
        self.params = params

    @property
    def period(self) -> float:
        """Seconds of sim time between two iterations."""
        return float(self.params.get("period", 0.1))

    def setup(self) -> None:
        """Once, when the process starts: subscribe to inputs, declare outputs."""

    def on_wake(self) -> None:
        """The parent woke this schema (SLEPT → awake)."""

    def preconditions(self) -> bool:
        """Actuation schemas: does the current situation lie in the activation region?"""
        return True

    def iterate(self) -> None:
        """One iteration, every period while awake."""

    def on_sleep(self) -> None:
        """The schema is put back to sleep (by its parent, or because its parent lost
        control). Actuation schemas need not stop the motors: the runtime does."""

    def on_state(self, old: SchemaState, new: SchemaState) -> None:
        """Any state change, after ``on_wake`` / before ``on_sleep``."""

    def on_modulate(self, changed: dict[str, Any]) -> None:
        """Modulation parameters changed; ``self.params`` already holds the new values."""

    def on_clock_reset(self) -> None:
        """The schema clock went back or a new simulation run began (a simulator restart or
        reset): inputs and times from before are void."""

    def required_children(self) -> list[str]:
        """As a parent: children without which its subtree must not drive (while any child
        of it is awake, the robot is held still unless these are alive, awake and fresh)."""
        return []

    def arbitrate(self, ready: list[str], awake: list[str]) -> str | None:
        """As a parent: choose the ACTIVE one among awake actuation children when zero or
        several are READY. Called from a transport thread: keep it a quick function of its
        arguments and ``self.params`` and of nothing else, since the runtime remembers each
        answer until this schema is commanded again (jde_runtime/core/arbitration_memory.py). The
        default: the earliest woken READY child, or nobody when none is READY."""
        return ready[0] if ready else None
