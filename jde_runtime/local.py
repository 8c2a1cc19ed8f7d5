"""An in-process closed loop: the real schemas, the real :class:`Hierarchy` and the
simulation stepped in lockstep, without Zenoh. Deterministic and much faster than real time;
the tool for tuning, for fast behaviour tests and for the ablation benchmark.

What stays the same as on the multi-process stack: the schema classes and their hooks in the
host's order (every ``period`` of sim time: ``preconditions`` → iteration report to the
hierarchy → ``iterate``), the hierarchy's action selection (a parent's ``arbitrate`` is called
directly), the motor gate (only :meth:`Hierarchy.motor_owner`'s commands reach the simulator;
a zero command when nobody owns the motors) and the messages, which travel encoded and are
decoded with the subscriber's type. What differs: no transport delay (unless
``command_delay_s`` is given), and requests a hook makes (wake, sleep, modulate) are applied
right after that hook returns.

    runtime = LocalRuntime.navigation(overrides={"vff": ["v_max=0.5"]})
    runtime.reset(reset_request("office", (2.0, 12.25, 0.0)))
    runtime.request("navigation", "wake", goal_x=10.0, goal_y=12.25, goal_id=1)
    runtime.run_until(lambda: runtime.status_phase(1) in ("arrived", "failed"), 60.0)
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from jde_runtime.hierarchy import Hierarchy, RequestRefused
from jde_runtime.host import merge_params
from jde_runtime.params import apply_overrides, node_params
from jde_runtime.protocol import (
    OPERATOR,
    Keys,
    MotorCommand,
    NavigationStatus,
    SimReset,
)
from jde_runtime.registry import resolve
from jde_runtime.schema import Schema, Subscription
from jde_runtime.states import SchemaKind, SchemaState
from jde_runtime.wire import MalformedMessage, Message
from simulator.engine import SimConfig, Simulation

log = logging.getLogger("jde.local")
NAVIGATION = ("navigation", "build-gradient", "follow-gradient", "vff")


class LocalContext:
    """The :class:`~jde_runtime.schema.SchemaContext` of one schema in a LocalRuntime."""

    def __init__(self, runtime: LocalRuntime, name: str, kind: SchemaKind) -> None:
        self.name = name
        self.kind = kind
        self.log = logging.getLogger(f"jde.{name}")
        self.keys = runtime.keys
        self._runtime = runtime
        self._state = SchemaState.SLEPT

    @property
    def state(self) -> SchemaState:
        return self._state

    @property
    def active(self) -> bool:
        return self._state is SchemaState.ACTIVE

    def now(self) -> float:
        return self._runtime.sim.time

    def subscribe(self, key: str, message_type: type[Message],
                  history: int = 0) -> Subscription[Message]:
        return self._runtime.subscribe(key, message_type, history)

    def query(self, key: str, message_type: type[Message], payload: Message | None = None,
              timeout: float = 2.0) -> Any:
        return self._runtime.query(key, message_type)

    def publish(self, key: str, message: Message) -> None:
        self._runtime.deliver(key, message)

    def serve(self, key: str, reply: Callable[[], Message | None]) -> None:
        self._runtime.served[key] = reply

    def command_motors(self, v: float, w: float, stamp: float = 0.0, seq: int = 0) -> bool:
        if not self.active or self.kind is not SchemaKind.ACTUATION:
            return False
        self._runtime.motors(self.name, MotorCommand(v=float(v), w=float(w), source=self.name,
                                                     stamp=max(0.0, float(stamp)),
                                                     seq=int(seq)))
        return True

    def wake(self, child: str, **params: Any) -> bool:
        return self._request(child, "wake", params)

    def sleep(self, child: str) -> bool:
        return self._request(child, "sleep", {})

    def modulate(self, child: str, **params: Any) -> bool:
        return self._request(child, "modulate", params)

    def child_state(self, child: str) -> SchemaState:
        record = self._runtime.hierarchy.schemas.get(child)
        return record.state if record is not None else SchemaState.SLEPT

    def _request(self, child: str, action: str, params: dict[str, Any]) -> bool:
        if not self.active:
            return False
        self._runtime.pending.append((self.name, child, action, dict(params)))
        return True


@dataclass
class Hosted:
    """One schema in the loop: its instance, context and next due time (s sim)."""

    schema: Schema
    ctx: LocalContext
    next_due: float | None = None
    iterations: int = 0


class LocalRuntime:
    """Schemas + hierarchy + simulation in one thread, in lockstep with the physics step.

    ``schemas``: (name, class, params) in the order they iterate when due at the same step.
    ``command_delay_s``: sim seconds between a motor command and its application (emulates
    the transport; 0 = the next physics step).
    """

    def __init__(self, schemas: Iterable[tuple[str, type[Schema], dict[str, Any]]],
                 sim_config: SimConfig | None = None, robot: str = "local",
                 command_delay_s: float = 0.0) -> None:
        self.keys = Keys(robot)
        self.sim = Simulation(sim_config or SimConfig.from_params(node_params("simulator")),
                              self.keys, self.deliver)
        self.command_delay_s = float(command_delay_s)
        self.hierarchy = Hierarchy(self._notify, self._arbitrate)
        self.holders: dict[str, list[tuple[type[Message], Subscription[Message]]]] = {}
        self.taps: dict[str, list[Callable[[Message], None]]] = {}
        self.served: dict[str, Callable[[], Message | None]] = {}
        self.pending: deque[tuple[str, str, str, dict[str, Any]]] = deque()
        self.hosted: dict[str, Hosted] = {}
        self.dropped = 0
        self._owner: str | None = None
        self._delayed: deque[tuple[float, MotorCommand]] = deque()
        self._status = self.subscribe(self.keys.schema_status("navigation"), NavigationStatus)
        for name, cls, params in schemas:
            ctx = LocalContext(self, name, cls.kind)
            self.hosted[name] = Hosted(cls(ctx, dict(params)), ctx)
        for name, hosted in self.hosted.items():
            hosted.schema.setup()
            self.hierarchy.appeared(name, hosted.ctx.kind, hosted.schema.period,
                                    hosted.schema.params)

    @classmethod
    def navigation(cls, overrides: Mapping[str, Iterable[str]] | None = None,
                   **kwargs: Any) -> LocalRuntime:
        """The four navigation schemas with their params.yaml sections plus ``overrides``
        (schema name → ``key=value`` list)."""
        overrides = overrides or {}
        unknown = set(overrides) - set(NAVIGATION)
        if unknown:
            raise ValueError(f"overrides for unknown schemas {sorted(unknown)}")
        specs = []
        for name in NAVIGATION:
            schema_type = resolve(name)
            params = apply_overrides(node_params(schema_type.node), list(overrides.get(name, ())))
            specs.append((name, schema_type, params))
        return cls(specs, **kwargs)

    # --- the outside world (operator and simulator side) ------------------------------------
    def reset(self, request: SimReset) -> None:
        """Reconfigure the simulation (sim time restarts at 0, as over Zenoh the schemas see
        a new clock epoch: awake ones iterate at once). Raises ValueError when refused."""
        reply = self.sim.configure(request)
        if not reply.ok:
            raise ValueError(f"reset refused: {reply.error}")
        self._delayed.clear()
        for hosted in self.hosted.values():
            hosted.next_due = None

    def request(self, target: str, action: str, **params: Any) -> None:
        """An operator request (jde-ctl); raises RequestRefused when not allowed."""
        self.hierarchy.request(OPERATOR, target, action, params)

    def tap(self, key: str, callback: Callable[[Message], None]) -> None:
        """Call ``callback(message)`` for everything published on ``key`` (observers)."""
        self.taps.setdefault(key, []).append(callback)

    def record(self, key: str) -> list[Message]:
        """A list that collects everything published on ``key`` from now on."""
        into: list[Message] = []
        self.tap(key, into.append)
        return into

    def state(self, name: str) -> SchemaState:
        return self.hierarchy.schemas[name].state

    def status_phase(self, goal_id: int) -> str:
        """Phase of Navigation's latest status for ``goal_id`` ("" before any)."""
        status = self._status.value
        return status.phase if status is not None and status.goal_id == goal_id else ""

    # --- running ----------------------------------------------------------------------------
    def step(self) -> None:
        """One physics step, then every schema that falls due iterates."""
        now = self.sim.time
        while self._delayed and self._delayed[0][0] <= now + 1e-9:
            self.sim.command(self._delayed.popleft()[1])
        self.sim.step()
        for hosted in self.hosted.values():
            self._maybe_iterate(hosted)

    def run_until(self, done: Callable[[], object], max_time: float) -> bool:
        """Step until ``done()`` is truthy (True) or ``max_time`` s of sim time passed."""
        end = self.sim.time + max_time
        while self.sim.time < end - 1e-9:
            self.step()
            if done():
                return True
        return False

    def _maybe_iterate(self, hosted: Hosted) -> None:
        ctx, schema = hosted.ctx, hosted.schema
        if not ctx.state.awake:
            return
        now = self.sim.time
        if hosted.next_due is None:
            hosted.next_due = now
        if now + 1e-9 < hosted.next_due:
            return
        preconditions = True
        if ctx.kind is SchemaKind.ACTUATION:
            preconditions = bool(self._call(ctx, "preconditions", schema.preconditions))
        hosted.iterations += 1
        self.hierarchy.report(ctx.name, preconditions=preconditions, stamp=now, wall=0.0,
                              duration=0.0, reported_state=ctx.state)
        if ctx.state.awake:  # the report may have put it (or its parent) to sleep
            self._call(ctx, "iterate", schema.iterate)
        self._apply_requests()
        # As the host: later iterations fall on multiples of the period (sim time), right
        # after the sensor data the simulation emitted at those instants.
        period = schema.period
        hosted.next_due = (math.floor(now / period + 1e-6) + 1) * period

    def _call(self, ctx: LocalContext, hook: str, function: Callable[..., Any],
              *args: Any) -> Any:
        try:
            return function(*args)
        except Exception:  # as in the host: a failing hook is logged and the loop goes on
            ctx.log.exception("%s hook of %s failed", hook, ctx.name)
            return False if hook == "preconditions" else None

    def _apply_requests(self) -> None:
        while self.pending:
            requester, target, action, params = self.pending.popleft()
            try:
                self.hierarchy.request(requester, target, action, params)
            except RequestRefused as error:
                log.warning("refused %s of %s by %s: %s", action, target, requester, error)

    # --- messages ---------------------------------------------------------------------------
    def subscribe(self, key: str, message_type: type[Message],
                  history: int = 0) -> Subscription[Message]:
        holder: Subscription[Message] = Subscription(history)
        self.holders.setdefault(key, []).append((message_type, holder))
        return holder

    def deliver(self, key: str, message: Message) -> None:
        """Publish ``message`` on ``key``: encoded once, decoded per subscriber type."""
        holders = self.holders.get(key, ())
        if holders:
            raw = message.encode()
            for message_type, holder in holders:
                try:
                    holder.receive(message_type.decode(raw))
                except MalformedMessage as error:
                    self.dropped += 1
                    log.warning("dropped a message on %s: %s", key, error)
        for callback in self.taps.get(key, ()):
            callback(message)

    def query(self, key: str, message_type: type[Message]) -> Any:
        if key == self.keys.map:
            message: Message | None = self.sim.grid_message() if self.sim.map else None
        else:
            reply = self.served.get(key)
            message = reply() if reply is not None else None
        if message is None:
            return None
        try:
            return message_type.decode(message.encode())
        except MalformedMessage as error:
            self.dropped += 1
            log.warning("dropped a reply on %s: %s", key, error)
            return None

    def motors(self, name: str, command: MotorCommand) -> None:
        """The runtime's motor gate."""
        if name == self.hierarchy.motor_owner():
            self._to_sim(command)

    def _to_sim(self, command: MotorCommand) -> None:
        if self.command_delay_s > 0.0:
            self._delayed.append((self.sim.time + self.command_delay_s, command))
        else:
            self.sim.command(command)

    # --- hierarchy callbacks ----------------------------------------------------------------
    def _notify(self, name: str, state: SchemaState, params: dict[str, Any],
                reason: str) -> None:
        hosted = self.hosted.get(name)
        if hosted is not None:
            ctx, schema = hosted.ctx, hosted.schema
            changed = merge_params(schema.params, params, ctx.log)
            if changed:
                self._call(ctx, "on_modulate", schema.on_modulate, changed)
            self._transition(hosted, state)
        owner = self.hierarchy.motor_owner()
        if owner != self._owner:
            self._owner = owner
            if owner is None:
                self._to_sim(MotorCommand(v=0.0, w=0.0, source="runtime"))

    def _transition(self, hosted: Hosted, new: SchemaState) -> None:
        ctx, schema = hosted.ctx, hosted.schema
        old = ctx.state
        if ctx.kind is SchemaKind.PERCEPTIVE and new in (SchemaState.CHECKING,
                                                         SchemaState.READY):
            new = SchemaState.ACTIVE
        if new is old:
            return
        if not new.awake:
            self._call(ctx, "on_state", schema.on_state, old, new)
            self._call(ctx, "on_sleep", schema.on_sleep)
            ctx._state = new
        else:
            ctx._state = new
            if not old.awake:
                hosted.next_due = None
                self._call(ctx, "on_wake", schema.on_wake)
            self._call(ctx, "on_state", schema.on_state, old, new)

    def _arbitrate(self, parent: str, ready: list[str], awake: list[str]) -> str | None:
        hosted = self.hosted.get(parent)
        if hosted is None:
            return None
        try:
            return hosted.schema.arbitrate(list(ready), list(awake)) or None
        except Exception:
            hosted.ctx.log.exception("arbitrate hook of %s failed", parent)
            return None
