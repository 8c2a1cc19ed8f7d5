"""An in-process closed loop: the real schemas, the real :class:`Hierarchy` and the
simulation stepped in lockstep, without Zenoh. Deterministic and much faster than real time;
the tool for tuning, for fast behaviour tests and for the ablation benchmark.

What stays the same as on the multi-process stack: the schema classes and their lifecycle
(:class:`~jde_runtime.core.lifecycle.HostedSchema`: the hooks' order, the period grid of sim time,
the gate), the hierarchy's action selection (a parent's ``arbitrate`` is called
directly), the motor gate (only :meth:`Hierarchy.motor_owner`'s commands reach the simulator;
a zero command when nobody owns the motors) and the messages, which travel encoded and are
decoded with the subscriber's type. What differs: no transport delay (unless
``command_delay_s`` is given), and requests a hook makes (wake, sleep, modulate) are applied
right after that hook returns.

    runtime = LocalRuntime.registered(overrides={"vff": ["v_max=0.5"]})
    runtime.reset(reset_request("office", (2.0, 12.25, 0.0)))
    runtime.request("navigation", "wake", goal_x=10.0, goal_y=12.25, goal_id=1)
    runtime.run_until(lambda: runtime.status_phase(1) in ("arrived", "failed"), 60.0)
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from jde_runtime.config.params import apply_overrides, modulation_merger, node_params
from jde_runtime.config.plugins import registered_schemas
from jde_runtime.config.registry import resolve
from jde_runtime.config.robot_body import overrides as robot_overrides
from jde_runtime.core.hierarchy import Hierarchy, RequestRefused
from jde_runtime.core.lifecycle import HostedSchema
from jde_runtime.core.schema import Schema, Subscription
from jde_runtime.core.states import SchemaState
from jde_runtime.wire.codec import MalformedMessage, Message
from jde_runtime.wire.keys import OPERATOR, Keys
from jde_runtime.wire.runtime_messages import IterationReport, MotorCommand
from schemas.navigation_messages import NAVIGATION_SCHEMA, NavigationStatus
from simulator.engine import SimConfig, Simulation
from simulator.sim_messages import SimReset

log = logging.getLogger("jde.local")


class LocalContext(HostedSchema):
    """One schema in a LocalRuntime: the shared lifecycle, with the loop as transport."""

    def __init__(self, runtime: LocalRuntime, schema_type: type[Schema], name: str,
                 params: dict[str, Any]) -> None:
        self.keys = runtime.keys
        self._runtime = runtime
        super().__init__(schema_type, name, params,
                         modulation_merger(schema_type.node or name))

    def now(self) -> float:
        return self._runtime.sim.time

    def subscribe(self, key: str, message_type: type[Message], history: int = 0,
                  iterate_on_arrival: bool = False) -> Subscription[Message]:
        # Lockstep: the loop orders every iteration, so an arrival makes none.
        return self._runtime.subscribe(key, message_type, history)

    def query(self, key: str, message_type: type[Message], payload: Message | None = None,
              timeout: float = 2.0) -> Any:
        return self._runtime.query(key, message_type)

    def publish(self, key: str, message: Message) -> None:
        self._runtime.deliver(key, message)

    def serve(self, key: str, reply: Callable[[], Message | None]) -> None:
        self._runtime.served[key] = reply

    def child_state(self, child: str) -> SchemaState:
        record = self._runtime.hierarchy.schemas.get(child)
        return record.state if record is not None else SchemaState.SLEPT

    def send_motors(self, command: MotorCommand) -> None:
        self._runtime.motors(self.name, command)

    def send_request(self, child: str, action: str, params: dict[str, Any]) -> None:
        self._runtime.pending.append((self.name, child, action, params))

    def send_report(self, report: IterationReport) -> None:
        self._runtime.hierarchy.report(
            self.name, preconditions=report.preconditions, stamp=report.stamp, wall=0.0,
            duration=0.0, reported_state=SchemaState(report.state))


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
        self.hosted: dict[str, LocalContext] = {}
        self.dropped = 0
        self._owner: str | None = None
        self._delayed: deque[tuple[float, MotorCommand]] = deque()
        self._status = self.subscribe(self.keys.schema_status(NAVIGATION_SCHEMA),
                                      NavigationStatus)
        for name, cls, params in schemas:
            self.hosted[name] = LocalContext(self, cls, name, dict(params))
        for name, hosted in self.hosted.items():
            hosted.setup()
            self.hierarchy.appeared(name, hosted.kind, hosted.schema.period,
                                    hosted.schema.params)

    @classmethod
    def registered(cls, overrides: Mapping[str, Iterable[str]] | None = None,
                   robot: Mapping[str, float] | None = None, traces: Path | None = None,
                   **kwargs: Any) -> LocalRuntime:
        """Every registered schema (the stack's list) with its parameters plus
        ``overrides`` (schema name → ``key=value`` list); ``robot``: a ``robot:`` section
        (radius, speeds, accelerations) for the simulator and every schema, as a scenario
        file's gives the whole stack; ``traces``: Navigation's trace_dir (an override of it
        still wins)."""
        overrides = {name: list(values) for name, values in (overrides or {}).items()}
        if traces is not None:
            overrides.setdefault(NAVIGATION_SCHEMA, []).insert(0, f"trace_dir={traces}")
        body = robot_overrides(robot or {})
        if body and "sim_config" not in kwargs:
            kwargs["sim_config"] = SimConfig.from_params(
                apply_overrides(node_params("simulator"), body, node="simulator"))
        names = registered_schemas()
        unknown = set(overrides) - set(names)
        if unknown:
            raise ValueError(f"overrides for unknown schemas {sorted(unknown)}")
        specs = []
        for name in names:
            schema_type = resolve(name)
            params = apply_overrides(node_params(schema_type.node),
                                     body + list(overrides.get(name, ())),
                                     node=schema_type.node)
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
            hosted.clock_reset()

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
            if hosted.tick(self.sim.time):
                self._apply_requests()

    def run_until(self, done: Callable[[], object], max_time: float) -> bool:
        """Step until ``done()`` is truthy (True) or ``max_time`` s of sim time passed."""
        end = self.sim.time + max_time
        while self.sim.time < end - 1e-9:
            self.step()
            if done():
                return True
        return False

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
            hosted.command(state, params)
        owner = self.hierarchy.motor_owner()
        if owner != self._owner:
            self._owner = owner
            if owner is None:
                self._to_sim(MotorCommand(v=0.0, w=0.0, source="runtime"))

    def _arbitrate(self, parent: str, ready: list[str], awake: list[str]) -> str | None:
        hosted = self.hosted.get(parent)
        return hosted.arbitrate(ready, awake) if hosted is not None else None
