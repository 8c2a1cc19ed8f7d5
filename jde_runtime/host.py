"""Runs one schema in its process: the framework-owned loop and the Zenoh side of the
:class:`~jde_runtime.schema.SchemaContext`.

Zenoh callbacks only store the latest inputs or queue events; one thread (the caller of
:meth:`SchemaHost.run`) applies the runtime's commands, answers served queries and runs
the iterations, so schema hooks never run concurrently (``arbitrate`` excepted).
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh

from jde_runtime import declarations
from jde_runtime.clock import ClockMode, SchemaClock
from jde_runtime.identity import ProcessIdentity, ReplyGate, SchemaHello, SchemaRefusal
from jde_runtime.protocol import (
    ActivationRequest,
    ArbitrationReply,
    ArbitrationRequest,
    Clock,
    IterationReport,
    Keys,
    MotorCommand,
    SchemaCommand,
    SchemaDescription,
    StateChange,
)
from jde_runtime.schema import Schema, Subscription
from jde_runtime.states import SchemaKind, SchemaState
from jde_runtime.wire import DropCounter, MalformedMessage, Message, ParamValue, decode_or_drop
from jde_runtime.zenoh_session import RELIABLE_DELIVERY

MAX_WAIT_S = 0.05


class SchemaHost:
    """Hosts ``schema_type`` under ``name`` on an open Zenoh session."""

    def __init__(self, session: zenoh.Session, keys: Keys, schema_type: type[Schema],
                 name: str, params: dict[str, Any], clock_mode: ClockMode,
                 stop: threading.Event) -> None:
        self.name = name
        self.log = logging.getLogger(f"jde.{name}")
        self._session = session
        self._keys = keys
        self._kind = schema_type.kind
        self._stop = stop
        self._clock = SchemaClock(clock_mode)
        self._events: queue.Queue[tuple[Any, ...]] = queue.Queue()
        self._tick_pending = threading.Event()
        self._drops = DropCounter(self.log)
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._declared: list[Any] = []
        self._child_states: dict[str, SchemaState] = {}
        self._served: dict[str, Callable[[], Message | None]] = {}
        self._state = SchemaState.SLEPT
        self._command_seq = 0
        self._iteration = 0
        self._last_duration = 0.0
        self._next_due: float | None = None
        self._clock_epoch = -1
        self._description = b""
        # Identity (jde_runtime/identity.py) and declared policy (jde_runtime/declarations.py).
        self.identity = ProcessIdentity()
        self.refused: str | None = None  # why the runtime refused this process, if it did
        self._gate = ReplyGate(session, keys, self.log)
        self._declaration = declarations.declaration(schema_type.node or name)
        self._ranges = declarations.wire_ranges(self._declaration)
        self._to_runtime = {keys.schema_report(name), keys.schema_motors(name),
                            keys.schema_request(name)}
        self.schema = schema_type(self, params)
        self._refresh_description()

    # --- SchemaContext ------------------------------------------------------------------------
    @property
    def state(self) -> SchemaState:
        return self._state

    @property
    def active(self) -> bool:
        return self._state is SchemaState.ACTIVE

    @property
    def keys(self) -> Keys:
        return self._keys

    def now(self) -> float:
        now = self._clock.now()
        return 0.0 if now is None else now

    def subscribe(self, key: str, message_type: type[Message],
                  history: int = 0) -> Subscription[Message]:
        holder: Subscription[Message] = Subscription(history)

        def receive(sample: zenoh.Sample) -> None:
            message = decode_or_drop(message_type, sample.payload.to_bytes(), key, self._drops)
            if message is not None:
                holder.receive(message)

        self._declared.append(self._session.declare_subscriber(key, receive))
        return holder

    def query(self, key: str, message_type: type[Message], payload: Message | None = None,
              timeout: float = 2.0) -> Any:
        raw = payload.encode() if payload is not None else None
        # Every reply, not only the latest: the gate keeps the owner's and ignores others'.
        for reply in self._session.get(key, payload=raw, timeout=timeout,
                                       consolidation=zenoh.ConsolidationMode.NONE):
            if reply.ok is None or not self._gate.accept(key, reply):
                continue
            try:
                return message_type.decode(reply.ok.payload.to_bytes())
            except MalformedMessage as error:
                self._drops.drop(key, str(error))
        return None

    def publish(self, key: str, message: Message) -> None:
        # What goes to the runtime carries the secret nonce: it proves which process sent it.
        attachment = self.identity.attachment if key in self._to_runtime else None
        self._publisher(key).put(message.encode(), attachment=attachment)

    def serve(self, key: str, reply: Callable[[], Message | None]) -> None:
        self._served[key] = reply
        self._declared.append(self._session.declare_queryable(
            key, lambda query: self._events.put(("serve", key, query))))

    def command_motors(self, v: float, w: float, stamp: float = 0.0, seq: int = 0) -> bool:
        if not self.active or self._kind is not SchemaKind.ACTUATION:
            self.log.debug("motor command dropped: %s is %s", self.name, self._state.value)
            return False
        self.publish(self._keys.schema_motors(self.name),
                     MotorCommand(v=float(v), w=float(w), source=self.name,
                                  stamp=max(0.0, float(stamp)), seq=int(seq)))
        return True

    def wake(self, child: str, **params: Any) -> bool:
        return self._request(child, "wake", params)

    def sleep(self, child: str) -> bool:
        return self._request(child, "sleep", {})

    def modulate(self, child: str, **params: Any) -> bool:
        return self._request(child, "modulate", params)

    def child_state(self, child: str) -> SchemaState:
        return self._child_states.get(child, SchemaState.SLEPT)

    # --- the loop -------------------------------------------------------------------------
    def run(self) -> None:
        """Declare everything, announce liveliness, and loop until the stop event is set."""
        keys, session = self._keys, self._session
        self._declared += [
            session.declare_queryable(keys.schema_describe(self.name), self._on_describe),
            session.declare_queryable(keys.schema_arbitrate(self.name), self._on_arbitrate),
            session.declare_subscriber(keys.schema_command(self.name), self._on_command),
            session.declare_subscriber(keys.schema_refused(self.name), self._on_refused),
            session.declare_subscriber(keys.any_state, self._on_state_change),
            session.declare_subscriber(keys.clock, self._on_clock),
            session.liveliness().declare_subscriber(keys.runtime_alive, self._on_runtime,
                                                    history=True),
        ]
        self._call("setup", self.schema.setup)
        # The token comes last: when the runtime sees it, describe already answers.
        self._declared.append(session.liveliness().declare_token(keys.schema_alive(self.name)))
        # A second process under a live name adds no liveliness event: say hello instead.
        self.publish(keys.schema_hello(self.name), SchemaHello(
            name=self.name, instance=self.identity.instance, pid=self.identity.pid,
            host=self.identity.host))
        self.log.info("%s schema %s up (period %.3f s, clock %s)", self._kind.value, self.name,
                      self.schema.period, self._clock.mode.value)
        try:
            while not self._stop.is_set():
                try:
                    event = self._events.get(timeout=self._wait_time())
                except queue.Empty:
                    event = None
                if event is not None:
                    self._handle(event)
                self._maybe_iterate()
        finally:
            if self._state.awake:
                self._transition(SchemaState.SLEPT)
            for entity in reversed(self._declared):
                entity.undeclare()
            self._declared.clear()

    def _wait_time(self) -> float:
        if self._clock.uses_sim or self._next_due is None or not self._state.awake:
            return MAX_WAIT_S
        return min(MAX_WAIT_S, max(0.0, self._next_due - self.now()))

    def _handle(self, event: tuple[Any, ...]) -> None:
        kind = event[0]
        if kind == "command":
            self._apply_command(event[1])
        elif kind == "tick":
            self._tick_pending.clear()
        elif kind == "serve":
            self._answer(event[1], event[2])
        elif kind == "runtime_lost" and self._state.awake:
            self.log.warning("runtime lost: going to sleep until it commands again")
            self._transition(SchemaState.SLEPT)

    def _maybe_iterate(self) -> None:
        if not self._state.awake:
            return
        now = self._clock.now()
        if now is None:
            return
        if self._next_due is None or self._clock.epoch != self._clock_epoch:
            self._next_due, self._clock_epoch = now, self._clock.epoch
        if now + 1e-9 < self._next_due:
            return
        started = time.perf_counter()
        wall_time = time.time()
        preconditions = True
        if self._kind is SchemaKind.ACTUATION:
            preconditions = bool(self._call("preconditions", self.schema.preconditions))
        self._iteration += 1
        self.publish(self._keys.schema_report(self.name), IterationReport(
            name=self.name, iteration=self._iteration, stamp=max(0.0, now),
            preconditions=preconditions, state=self._state.value,
            duration_s=self._last_duration, seq=self._command_seq, wall_time=wall_time))
        self._call("iterate", self.schema.iterate)
        self._last_duration = time.perf_counter() - started
        # Later iterations fall on multiples of the period (sim time), so schemas of one period
        # iterate at the same instants, right after the sensor data published at those instants.
        period = self.schema.period
        self._next_due = (math.floor(now / period + 1e-6) + 1) * period

    # --- commands from the runtime ------------------------------------------------------------
    def _apply_command(self, command: SchemaCommand) -> None:
        self._command_seq = command.seq
        params = dict(command.params)
        for name, problem in declarations.refusals(self._ranges, params).items():
            self.log.warning("ignored modulation: %s", problem)
            del params[name]
        changed = self._merge_params(params)
        if changed:
            self._call("on_modulate", self.schema.on_modulate, changed)
        self._transition(SchemaState(command.state))

    def _merge_params(self, updates: dict[str, ParamValue]) -> dict[str, Any]:
        changed = merge_params(self.schema.params, updates, self.log)
        if changed:
            self._refresh_description()
        return changed

    def _transition(self, new: SchemaState) -> None:
        old = self._state
        if new is old:
            return
        if self._kind is SchemaKind.PERCEPTIVE and new in (SchemaState.CHECKING,
                                                           SchemaState.READY):
            self.log.warning("perceptive schema told to be %s: treated as ACTIVE", new.value)
            new = SchemaState.ACTIVE
        if not new.awake:
            self._call("on_state", self.schema.on_state, old, new)
            self._call("on_sleep", self.schema.on_sleep)
            self._state = new
        else:
            self._state = new
            if not old.awake:
                self._next_due = None  # iterate at once: the runtime waits for preconditions
                self._call("on_wake", self.schema.on_wake)
            self._call("on_state", self.schema.on_state, old, new)
        self.log.info("%s → %s", old.value, new.value)
        self._refresh_description()

    def _call(self, hook: str, function: Callable[..., Any], *args: Any) -> Any:
        try:
            return function(*args)
        except Exception:  # a failing hook is logged; the process and the loop go on
            self.log.exception("%s hook of %s failed", hook, self.name)
            return False if hook == "preconditions" else None

    def _answer(self, key: str, query: zenoh.Query) -> None:
        message = self._call("serve", self._served[key])
        try:
            if message is None:
                query.reply_err(b"nothing to serve yet")
            else:
                query.reply(key, message.encode())
        finally:
            query.drop()  # final now, not when the loop lets go of the event

    def _request(self, child: str, action: str, params: dict[str, Any]) -> bool:
        if not self.active:
            self.log.debug("%s of %s dropped: %s is %s", action, child, self.name,
                           self._state.value)
            return False
        self.publish(self._keys.schema_request(self.name), ActivationRequest(
            requester=self.name, target=child, action=action, params=params))
        return True

    def _refresh_description(self) -> None:
        identity, declared = self.identity, self._declaration
        self._description = SchemaDescription(
            name=self.name, kind=self._kind.value, period=self.schema.period,
            params=_wire_params(self.schema.params), state=self._state.value,
            pid=identity.pid, host=identity.host, instance=identity.instance,
            nonce=identity.nonce, zid=str(self._session.zid()), started=identity.started,
            operator_root=declared.operator_root if declared is not None else True,
            modulatable=self._ranges,
            stimuli=list(declared.stimuli) if declared is not None else []).encode()

    def _publisher(self, key: str) -> zenoh.Publisher:
        publisher = self._publishers.get(key)
        if publisher is None:
            publisher = self._publishers[key] = self._session.declare_publisher(
                key, congestion_control=RELIABLE_DELIVERY, express=True)
            self._declared.append(publisher)
        return publisher

    # --- Zenoh callbacks ----------------------------------------------------------------------
    def _on_command(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        command = decode_or_drop(SchemaCommand, sample.payload.to_bytes(), key, self._drops)
        if command is not None:
            self._events.put(("command", command))

    def _on_clock(self, sample: zenoh.Sample) -> None:
        clock = decode_or_drop(Clock, sample.payload.to_bytes(), self._keys.clock, self._drops)
        if clock is None or self._clock.mode is ClockMode.WALL:
            return
        self._clock.on_clock(clock)
        if not self._tick_pending.is_set():
            self._tick_pending.set()
            self._events.put(("tick",))

    def _on_state_change(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        change = decode_or_drop(StateChange, sample.payload.to_bytes(), key, self._drops)
        if change is not None:
            self._child_states[change.name] = SchemaState(change.state)

    def _on_refused(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        refusal = decode_or_drop(SchemaRefusal, sample.payload.to_bytes(), key, self._drops)
        if refusal is not None and refusal.instance == self.identity.instance:
            self.refused = refusal.reason or "refused by the runtime"
            self.log.error("the runtime refused this process (instance %s): %s; exiting",
                           self.identity.instance, self.refused)
            self._stop.set()

    def _on_runtime(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.DELETE:
            self._events.put(("runtime_lost",))

    def _on_describe(self, query: zenoh.Query) -> None:
        query.reply(self._keys.schema_describe(self.name), self._description)

    def _on_arbitrate(self, query: zenoh.Query) -> None:
        key = self._keys.schema_arbitrate(self.name)
        raw = query.payload.to_bytes() if query.payload is not None else b""
        request = decode_or_drop(ArbitrationRequest, raw, key, self._drops)
        if request is None:
            query.reply_err(b"malformed arbitration request")
            return
        try:
            winner = self.schema.arbitrate(list(request.ready), list(request.awake)) or ""
        except Exception:
            self.log.exception("arbitrate hook of %s failed", self.name)
            winner = ""
        query.reply(key, ArbitrationReply(winner=winner).encode())


def merge_params(params: dict[str, Any], updates: dict[str, Any],
                 log: logging.Logger) -> dict[str, Any]:
    """Apply modulation ``updates`` to ``params`` in place and return what changed: unknown
    keys and values of another type than the current one are logged and ignored."""
    changed = {}
    for key, value in updates.items():
        current = params.get(key)
        if key not in params:
            log.warning("ignored unknown parameter %s=%r", key, value)
        elif not _same_type(current, value):
            log.warning("ignored %s=%r: expected a %s", key, value, type(current).__name__)
        elif current != value:
            changed[key] = float(value) if isinstance(current, float) else value
    params.update(changed)
    if changed:
        log.info("modulated: %s", changed)
    return changed


def _same_type(current: Any, value: Any) -> bool:
    if isinstance(current, bool) or isinstance(value, bool):
        return isinstance(current, bool) and isinstance(value, bool)
    if isinstance(current, (int, float)):
        return isinstance(value, (int, float))
    return type(current) is type(value)


def _wire_params(params: dict[str, Any]) -> dict[str, ParamValue]:
    """The parameters that fit a message (scalars and lists of numbers)."""
    result: dict[str, ParamValue] = {}
    for key, value in params.items():
        if isinstance(value, (bool, int, float, str)):
            result[key] = value
        elif isinstance(value, list) and all(isinstance(v, (int, float)) for v in value):
            result[key] = [float(v) for v in value]
    return result
