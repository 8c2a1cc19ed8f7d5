"""Runs one schema in its process: the framework-owned loop and the Zenoh side of the
:class:`~jde_runtime.core.schema.SchemaContext`.

The lifecycle (states, hook order, period grid, gate) is :class:`~jde_runtime.core.lifecycle.
HostedSchema`'s; this module adds only Zenoh. Zenoh callbacks only store the latest inputs or
queue events; one thread (the caller of :meth:`SchemaHost.run`) applies the runtime's commands,
answers served queries and runs the iterations, so schema hooks never run concurrently
(``arbitrate`` excepted).
"""

from __future__ import annotations

import contextlib
import enum
import functools
import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import zenoh

from jde_runtime.config import declarations
from jde_runtime.config.params import modulation_merger
from jde_runtime.core.lifecycle import HostedSchema
from jde_runtime.core.schema import Schema, Subscription
from jde_runtime.core.schema_clock import ClockMode, SchemaClock
from jde_runtime.core.states import SchemaKind, SchemaState
from jde_runtime.plumbing.driving_priority import DrivingPriority
from jde_runtime.security.authenticity import Signer
from jde_runtime.security.credentials import process_credentials
from jde_runtime.security.identity import ProcessIdentity, ReplyGate, SchemaHello, SchemaRefusal
from jde_runtime.security.sensor_gate import SensorGate
from jde_runtime.security.vouching import take_voucher
from jde_runtime.transport.dispatch import Dispatcher, decode_sample
from jde_runtime.transport.publishers import Publishers
from jde_runtime.transport.query import first_valid_reply
from jde_runtime.wire import runtime_messages as messages
from jde_runtime.wire.codec import DropCounter, Message, ParamValue, decode_or_drop
from jde_runtime.wire.keys import Keys

MAX_WAIT_S = 0.05
ORDER_CLOCK_WAIT_S = 5.0  # s wall: lockstep, the clock of an ordered instant is this late at most


class HostSignal(enum.Enum):
    """The loop's events that carry nothing: they only wake it."""

    ARRIVAL = "arrival"  # an input to iterate on arrived (its stamp: ``_arrival_stamp``)
    TICK = "tick"  # a sim clock was heard (one pending at a time)
    RUNTIME_LOST = "runtime lost"  # the runtime's liveliness token vanished


@dataclass(frozen=True)
class Serve:
    """A query on a key the schema serves, answered on the loop's thread."""

    key: str
    query: zenoh.Query


HostEvent = HostSignal | Serve | messages.SchemaCommand | messages.IterateNow
"""What the loop handles, dispatched with ``match``; the runtime's command and its lockstep
order are their own messages."""


class SchemaHost(HostedSchema):
    """Hosts ``schema_type`` under ``name`` on an open Zenoh session."""

    def __init__(self, session: zenoh.Session, keys: Keys, schema_type: type[Schema],
                 name: str, params: dict[str, Any], clock_mode: ClockMode,
                 stop: threading.Event) -> None:
        self._session = session
        self._keys = keys
        self._stop = stop
        self._clock = SchemaClock(clock_mode)
        self._events: queue.Queue[HostEvent] = queue.Queue()
        self._tick_pending = threading.Event()
        self._arrival = threading.Event()  # an input to iterate on arrived (not lockstep)
        self._arrival_stamp: float | None = None  # its stamp
        self._entities = contextlib.ExitStack()
        self._publishers = Publishers(session, self._entities)
        self._child_states: dict[str, SchemaState] = {}
        self._served: dict[str, Callable[[], Message | None]] = {}
        self._clock_epoch = 0  # SchemaClock epochs: 1 = the first sim clock heard
        self._description = b""
        self._lockstep = False  # the runtime's commands say whether it schedules iterations
        # lockstep: the iteration asked, not done yet
        self._order: messages.IterateNow | None = None
        self._order_since = 0.0  # s monotonic
        # Every subscription of the schema in arrival order (jde_runtime.transport.dispatch): the
        # data
        # of an instant come before its clock and its order.
        log = logging.getLogger(f"jde.{name}")
        # The simulator's sensor data only, signed under the key the runtime names for it.
        # A process with credentials (the secure stack) trusts no sample before that.
        self.sensors = SensorGate(session, keys, log, stop,
                                  closed=process_credentials()[0] is not None)
        self._inputs = Dispatcher(session, self._declare, self.sensors.admit)
        self._drops = DropCounter(log)
        # Identity (jde_runtime/security/identity.py) and declared policy
        # (jde_runtime/config/declarations.py).
        self.identity = ProcessIdentity()
        self._signer = Signer(self.identity.nonce)
        self._voucher = take_voucher()  # the supervisor's word (jde_runtime/security/vouching.py)
        self.refused: str | None = None  # why the runtime refused this process, if it did
        self._gate = ReplyGate(session, keys, log)
        self._declaration = declarations.declaration(schema_type.node or name)
        self._modulatable = declarations.wire_ranges(schema_type.node or name)
        self._priority = DrivingPriority(log)
        self._to_runtime = {keys.schema_report(name), keys.schema_motors(name),
                            keys.schema_request(name), keys.schema_iterated(name)}
        super().__init__(schema_type, name, params,
                         modulation_merger(schema_type.node or name), log)
        self.changed()

    # --- SchemaContext: the transport side ---------------------------------------------------
    @property
    def keys(self) -> Keys:
        return self._keys

    def now(self) -> float:
        now = self._clock.now()
        return 0.0 if now is None else now

    def subscribe(self, key: str, message_type: type[Message], history: int = 0,
                  iterate_on_arrival: bool = False) -> Subscription[Message]:
        holder: Subscription[Message] = Subscription(history)

        def receive(message: Message) -> None:
            holder.receive(message)
            stamp = getattr(message, "stamp", None)
            # Data of the next grid instant (a simulator's) wake nobody: its clock will.
            if iterate_on_arrival and not self.awaits(stamp):
                self._arrival_stamp = stamp  # the event only wakes the loop
                self._arrival.set()
                self._events.put(HostSignal.ARRIVAL)

        def decode(sample: zenoh.Sample) -> Callable[[], None] | None:
            # As it arrives, also while the sensor gate holds it; received once admitted.
            message = decode_or_drop(message_type, sample.payload.to_bytes(), key, self._drops)
            return None if message is None else functools.partial(receive, message)

        self._inputs.add_prepared(key, decode)
        return holder

    def query(self, key: str, message_type: type[Message], payload: Message | None = None,
              timeout: float = 2.0) -> Any:
        # Every reply as it comes: the gate keeps the owner's and ignores anyone else's.
        return first_valid_reply(self._session, key, message_type, payload, timeout,
                                 self._drops, accept=lambda reply: self._gate.accept(key, reply))

    def publish(self, key: str, message: Message) -> None:
        # What goes to the runtime carries a MAC under the secret nonce: it proves which
        # process sent it (jde_runtime/security/authenticity.py).
        raw = message.encode()
        attachment = self._signer.attachment(key, raw) if key in self._to_runtime else None
        self._publishers[key].put(raw, attachment=attachment)

    def serve(self, key: str, reply: Callable[[], Message | None]) -> None:
        self._served[key] = reply
        self._declare(self._session.declare_queryable(
            key, lambda query: self._events.put(Serve(key, query))))

    def child_state(self, child: str) -> SchemaState:
        return self._child_states.get(child, SchemaState.SLEPT)

    def send_motors(self, command: messages.MotorCommand) -> None:
        self.publish(self._keys.schema_motors(self.name), command)

    def send_request(self, child: str, action: str, params: dict[str, Any]) -> None:
        self.publish(self._keys.schema_request(self.name), messages.ActivationRequest(
            requester=self.name, target=child, action=action, params=params))

    def send_report(self, report: messages.IterationReport) -> None:
        self.publish(self._keys.schema_report(self.name), report)

    def changed(self) -> None:
        identity, declared = self.identity, self._declaration
        self._description = messages.SchemaDescription(
            name=self.name, kind=self.kind.value, period=self.schema.period,
            params=_wire_params(self.schema.params), state=self.state.value,
            pid=identity.pid, host=identity.host, parent=self.parent,
            suspended=self.suspended,
            requires=list(self.call("required_children", self.schema.required_children)
                          or []),
            instance=identity.instance, nonce=identity.nonce, zid=str(self._session.zid()),
            started=identity.started,
            operator_root=declared.operator_root if declared is not None else True,
            modulatable=self._modulatable,
            stimuli=list(declared.stimuli) if declared is not None else [],
            voucher=self._voucher).encode()

    def drive_changed(self) -> None:
        """An actuation schema holds its ``realtime_priority`` while it drives."""
        self._priority.follow(int(self.schema.params.get("realtime_priority", 0)),
                              self.active and self.kind is SchemaKind.ACTUATION)

    # --- the loop -------------------------------------------------------------------------
    def run(self) -> None:
        """Declare everything, announce liveliness, and loop until the stop event is set."""
        keys, session = self._keys, self._session
        with self._entities:
            self._declare(session.declare_queryable(keys.schema_describe(self.name),
                                                    self._on_describe))
            self._declare(session.declare_queryable(keys.schema_arbitrate(self.name),
                                                    self._on_arbitrate))
            self._inputs.add(keys.schema_command(self.name),
                             self._queued(messages.SchemaCommand))
            self._inputs.add(keys.any_state, self._on_state_change)
            self._inputs.add(keys.clock, self._on_clock)
            self._inputs.add(keys.schema_iterate(self.name),
                             self._queued(messages.IterateNow))
            self._inputs.add(keys.schema_refused(self.name), self._on_refused)
            self._declare(session.liveliness().declare_subscriber(
                keys.runtime_alive, self._on_runtime, history=True))
            self.setup()
            # The token comes last: when the runtime sees it, describe already answers.
            self._declare(session.liveliness().declare_token(keys.schema_alive(self.name)))
            # A second process under a live name adds no liveliness event: say hello instead.
            self.publish(keys.schema_hello(self.name), SchemaHello(
                name=self.name, instance=self.identity.instance, pid=self.identity.pid,
                host=self.identity.host))
            self.log.info("%s schema %s up (period %.3f s, clock %s)", self.kind.value,
                          self.name, self.schema.period, self._clock.mode.value)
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
                self.stop()

    def _declare(self, entity: Any) -> Any:
        """Keep ``entity`` until the loop ends (undeclared in reverse order)."""
        return self._entities.enter_context(entity)

    def _wait_time(self) -> float:
        if self._clock.uses_sim:
            return MAX_WAIT_S
        due = self.seconds_to_due(self.now())
        return MAX_WAIT_S if due is None else min(MAX_WAIT_S, due)

    def _handle(self, event: HostEvent) -> None:
        match event:
            case messages.SchemaCommand():
                self._apply(event)
            case HostSignal.TICK:
                self._tick_pending.clear()
            case Serve(key, query):
                self._answer(key, query)
            case HostSignal.RUNTIME_LOST:
                self.suspend()
            case messages.IterateNow():
                self._take_order(event)
            case HostSignal.ARRIVAL:
                pass  # it only woke the loop: the iteration on the arrival comes next

    def _take_order(self, order: messages.IterateNow) -> None:
        """Lockstep: the runtime's order to iterate at an instant (done when the clock is
        there: :meth:`_iterate_when_told`)."""
        self._lockstep = True
        if self._order is not None:  # superseded: the runtime gave up on it
            self.publish(self._keys.schema_iterated(self.name), messages.IterationDone(
                name=self.name, run=self._order.run, stamp=self._order.stamp, iterated=False))
        self._order, self._order_since = order, time.monotonic()

    def _apply(self, command: messages.SchemaCommand) -> None:
        """The runtime's command: the state, parent and modulation (within the declared
        ranges) it gives this schema."""
        if self.suspended:
            # State changes published while we were cut off never reached us: forget
            # the children's states (SLEPT until heard again; a parent wakes them).
            self._child_states.clear()
        self._lockstep = command.lockstep
        params = dict(command.params)
        for name, problem in declarations.refusals(self._modulatable, params).items():
            self.log.warning("ignored modulation: %s", problem)
            del params[name]
        self.command(SchemaState(command.state), params, command.seq, command.parent)

    def _maybe_iterate(self) -> None:
        now = self._follow_clock()
        if self._lockstep:
            self._iterate_when_told()
        elif now is not None:
            if self._arrival.is_set():
                self._arrival.clear()
                if self.arrived(now, self._arrival_stamp):
                    return
            self.tick(now)

    def _iterate_when_told(self) -> None:
        """Lockstep: iterate at the instant the runtime names once our clock is there (the
        simulator holds there: its data of that instant came before its clock), then say so,
        after every output of the iteration was published. An order that comes late (this
        schema was stuck and the world went on) is an iteration at our now; one of an old
        run is answered without iterating."""
        order = self._order
        if order is None:
            return
        now, run = self._clock.now(), self._clock.run
        if now is None or run < order.run or (run == order.run and now < order.stamp - 1e-9):
            if time.monotonic() - self._order_since < ORDER_CLOCK_WAIT_S:
                return  # the simulator's clock of that instant is still on its way
            self.log.warning("lockstep: no clock of instant %.3f s yet: iterating anyway",
                             order.stamp)
            self._clock.on_clock(messages.Clock(stamp=order.stamp, run=order.run))
        self._order = None
        at = self._follow_clock()
        next_due = None
        if at is not None and self._clock.run == order.run:
            next_due = self.iterate_at(at)
        self.publish(self._keys.schema_iterated(self.name), messages.IterationDone(
            name=self.name, run=order.run, stamp=order.stamp, iterated=next_due is not None,
            next_stamp=next_due or 0.0))

    def _follow_clock(self) -> float | None:
        """The schema clock now, after handling a jump of it (None before it is known)."""
        now = self._clock.now()
        if now is None:
            return None
        epoch = self._clock.epoch
        if epoch != self._clock_epoch:
            # The first sim clock only moves the grid; later jumps are a new simulation.
            if self._clock_epoch >= 1:
                self.clock_reset()
            else:
                self.restart_period_grid()
            self._clock_epoch = epoch
        return now

    def _answer(self, key: str, query: zenoh.Query) -> None:
        message = self.call("serve", self._served[key])
        try:
            if message is None:
                query.reply_err(b"nothing to serve yet")
            else:
                query.reply(key, message.encode())
        finally:
            query.drop()  # final now, not when the loop lets go of the event

    # --- Zenoh callbacks ----------------------------------------------------------------------
    def _queued(self, message_type: type[messages.SchemaCommand | messages.IterateNow]
                ) -> Callable[[zenoh.Sample], None]:
        """A callback that queues every sample decoding as ``message_type`` as an event (the
        loop's thread applies it)."""
        def queue_event(sample: zenoh.Sample) -> None:
            message = decode_sample(message_type, sample, self._drops)
            if message is not None:
                self._events.put(message)
        return queue_event

    def _on_clock(self, sample: zenoh.Sample) -> None:
        clock = decode_sample(messages.Clock, sample, self._drops)
        if clock is None or self._clock.mode is ClockMode.WALL:
            return
        self._clock.on_clock(clock)
        if not self._tick_pending.is_set():
            self._tick_pending.set()
            self._events.put(HostSignal.TICK)

    def _on_state_change(self, sample: zenoh.Sample) -> None:
        change = decode_sample(messages.StateChange, sample, self._drops)
        if change is not None:
            self._child_states[change.name] = SchemaState(change.state)

    def _on_refused(self, sample: zenoh.Sample) -> None:
        refusal = decode_sample(SchemaRefusal, sample, self._drops)
        if refusal is not None and refusal.instance == self.identity.instance:
            self.refused = refusal.reason or "refused by the runtime"
            self.log.error("the runtime refused this process (instance %s): %s; exiting",
                           self.identity.instance, self.refused)
            self._stop.set()

    def _on_runtime(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.DELETE:
            self._events.put(HostSignal.RUNTIME_LOST)

    def _on_describe(self, query: zenoh.Query) -> None:
        query.reply(self._keys.schema_describe(self.name), self._description)

    def _on_arbitrate(self, query: zenoh.Query) -> None:
        key = self._keys.schema_arbitrate(self.name)
        raw = query.payload.to_bytes() if query.payload is not None else b""
        request = decode_or_drop(messages.ArbitrationRequest, raw, key, self._drops)
        if request is None:
            query.reply_err(b"malformed arbitration request")
            return
        winner = self.arbitrate(list(request.ready), list(request.awake)) or ""
        query.reply(key, messages.ArbitrationReply(winner=winner).encode())


def _wire_params(params: dict[str, Any]) -> dict[str, ParamValue]:
    """The parameters that fit a message: scalars, lists of numbers and lists of such lists
    (rows: a polygon's corners, say)."""
    result: dict[str, ParamValue] = {}
    for key, value in params.items():
        if isinstance(value, (bool, int, float, str)):
            result[key] = value
        elif _numbers(value):
            result[key] = [float(v) for v in value]
        elif isinstance(value, (list, tuple)) and value and all(_numbers(row) for row in value):
            result[key] = [[float(v) for v in row] for row in value]
    return result


def _numbers(value: Any) -> bool:
    return isinstance(value, (list, tuple)) and all(isinstance(v, (int, float)) for v in value)
