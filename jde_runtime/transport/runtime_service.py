"""The JDE runtime (jde-runtime): tracks schema processes over Zenoh liveliness, routes
wake/sleep/modulation from parents to children, runs the per-level action selection and gates
motor commands. By default it hosts the Zenoh router on --router's endpoint (no separate
binary); --external-router makes it a client of a running router (e.g. zenohd) instead.

One worker thread owns the :class:`~jde_runtime.core.hierarchy.Hierarchy`; Zenoh callbacks only
queue what they hear.
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import logging
import queue
import sys
import threading
import time
from typing import Any

import zenoh

from jde_runtime.config import params as parameters
from jde_runtime.core.arbitration_memory import ArbitrationMemory
from jde_runtime.core.hierarchy import Hierarchy, RequestRefused
from jde_runtime.core.lockstep import Lockstep
from jde_runtime.core.states import SchemaKind, SchemaState
from jde_runtime.plumbing.memory import Trimmer
from jde_runtime.plumbing.process import (
    set_realtime,
    setup_logging,
    startup_errors,
    stop_on_signals,
)
from jde_runtime.security.authenticity import Signed, signed
from jde_runtime.security.identity import SchemaHello
from jde_runtime.security.ownership import Ownership
from jde_runtime.transport.dispatch import Dispatcher, decode_sample
from jde_runtime.transport.motor_gate import MotorGate
from jde_runtime.transport.publishers import Publishers
from jde_runtime.transport.query_budget import QueryBudget
from jde_runtime.transport.roll_call import RollCall
from jde_runtime.transport.runtime_events import (
    Alive,
    Describe,
    Motors,
    RuntimeEvent,
    RuntimeSignal,
    SimAlive,
    said_by,
)
from jde_runtime.transport.tree import TreeAnswers, tree_reply
from jde_runtime.transport.zenoh_session import (
    ZenohSettings,
    add_zenoh_arguments,
    open_session,
    settings_from_args,
)
from jde_runtime.wire.codec import DropCounter, MalformedMessage
from jde_runtime.wire.keys import OPERATOR, Keys, check_name
from jde_runtime.wire.runtime_messages import (
    ActivationRequest,
    ArbitrationReply,
    ArbitrationRequest,
    Clock,
    IterateNow,
    IterationDone,
    IterationReport,
    MotorCommand,
    SchemaCommand,
    StateChange,
    StepGrant,
)

log = logging.getLogger("jde.runtime")

class RuntimeService:
    """The runtime's Zenoh side: subscriptions, queryables and the worker thread."""

    def __init__(self, session: zenoh.Session, keys: Keys, settings: dict[str, Any],
                 lockstep: bool = False) -> None:
        self._session = session
        self._keys = keys
        self._arbitration_timeout = float(settings["arbitration_timeout_s"])
        self._stale_periods = float(settings["stale_periods"])
        self._stale_min_wall = float(settings["stale_min_wall_s"])
        self._stale_check = float(settings["stale_check_s"])
        self._sim_now: float | None = None  # latest sim clock stamp (None: no simulator)
        self._events: queue.Queue[RuntimeEvent] = queue.Queue()
        self._drops = DropCounter(log)
        # A parent retries a wake until the child is back: one line per kind every 5 s.
        self._refused = DropCounter(log, what="refused request")
        self._seq = itertools.count(1)
        # Which process owns each schema name (and the simulator):
        # jde_runtime/security/ownership.py.
        self._ownership = Ownership(session, keys, self._drops,
                                    lambda key, raw: self._publishers[key].put(raw))
        self._owners = self._ownership.schemas
        self._impostors = self._ownership.refused  # messages refused for their sender
        self._hierarchy = Hierarchy(self._notify, self._ask_parent)
        self._arbitrations = ArbitrationMemory()  # parents' answers, asked once each
        self._roll_call = RollCall(self._ownership, self._hierarchy, self._arbitrations,
                                   self._events, self._schema_now,
                                   float(settings["dead_after_s"]))
        # Lockstep: this worker schedules every iteration and grants the simulator its steps;
        # motor commands then go through the worker too, in arrival order
        # (jde_runtime.core.lockstep).
        self._lockstep = Lockstep(self._hierarchy, self._order, self._grant,
                                  self._hierarchy.mark_stale,
                                  float(settings["lockstep_wait_s"]),
                                  replay=self._replay) if lockstep else None
        self._clock_run = -1  # run of the latest clock (lockstep hears each new run)
        # The motor gate (jde_runtime.transport.motor_gate): the owner's commands only.
        self._gate = MotorGate(keys, self._hierarchy, float(settings["lease_periods"]),
                               self._genuine, self._schema_now, lockstep)
        self._lease = self._gate.lease
        self._worker = threading.Thread(target=self._run, name="runtime-worker", daemon=True)
        self._entities = contextlib.ExitStack()  # every declared entity, undeclared at stop
        self._publishers = Publishers(session, self._entities)
        # In batches, and within each role's budget (jde_runtime/transport/query_budget.py).
        self._tree = TreeAnswers(keys.runtime_tree, budget=QueryBudget(
            float(settings["tree_queries_per_s"])))
        self._trimmer = Trimmer()

    # --- lifecycle ------------------------------------------------------------------------
    def start(self) -> None:
        keys, session = self._keys, self._session
        # Same priority as the state changes, so observers see both streams in decision order.
        declare = self._entities.enter_context
        self._gate.start(self._publishers[keys.motors], declare(session.declare_publisher(
            keys.motors, congestion_control=zenoh.CongestionControl.DROP, express=True)))
        # What a schema says during an iteration: report, requests, motor command and
        # (lockstep) IterationDone, handled in that order (jde_runtime.transport.dispatch).
        inputs = Dispatcher(session, declare)
        inputs.add(keys.any_schema_report, self._on_report)
        inputs.add(keys.any_runtime_request, self._on_request)
        inputs.add(keys.any_schema_motors, self._on_motors)
        if self._lockstep is not None:
            inputs.add(keys.any_schema("iterated"), self._on_iterated)
        inputs.add(keys.any_schema("hello"), self._on_hello)
        # The clock on a thread of its own (Zenoh's indirect callback), not the Dispatcher's:
        # when this session hosts the router, a direct callback runs on the router's thread
        # that reads the simulator's link, before it forwards that clock to the schemas, so
        # every schema's clock waited for this one's decode, lease check and (secure stack)
        # signature check. Nothing the runtime hears needs ordering against the clock: what
        # it does at an instant (lockstep's orders) follows the clock; clocks keep their order.
        declare(session.declare_subscriber(keys.clock, zenoh.handlers.Callback(
            self._on_clock, indirect=True)))
        declare(session.liveliness().declare_subscriber(keys.sim_alive, self._on_sim_alive,
                                                        history=True))
        for tree in (keys.runtime_tree, f"{keys.runtime_tree}/*"):  # common key, roles' lanes
            declare(session.declare_queryable(tree, self._on_tree_query))
        declare(session.liveliness().declare_subscriber(keys.any_schema_alive, self._on_alive,
                                                        history=True))
        declare(session.liveliness().declare_token(keys.runtime_alive))
        self._worker.start()
        log.info("runtime up for robot %r%s", keys.robot,
                 " in lockstep" if self._lockstep is not None else "")

    def stop(self) -> None:
        self._events.put(RuntimeSignal.STOP)
        self._gate.stop()
        self._worker.join(timeout=2.0)
        self._entities.close()

    # --- Zenoh callbacks: queue only --------------------------------------------------------
    def _on_alive(self, sample: zenoh.Sample) -> None:
        name = self._keys.schema_of(str(sample.key_expr))
        if name is None:
            self._drops.drop(str(sample.key_expr), "not a schema liveliness key")
            return
        self._events.put(Alive(name, sample.kind == zenoh.SampleKind.PUT))

    def _genuine(self, name: str, message: Signed, key: str) -> bool:
        """Whether ``message`` comes from the process that owns ``name`` (its MAC and sequence
        number: jde_runtime/security/authenticity.py); if not, it is counted as an impostor's."""
        if self._owners.genuine(name, message):
            return True
        self._impostors.drop(key, "not from the process that owns the name")
        return False

    def _on_report(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        report = decode_sample(IterationReport, sample, self._drops)
        if report is not None:
            if self._keys.schema_of(key) != report.name:
                self._drops.drop(key, f"report names {report.name!r}")
                return
            if self._genuine(report.name, signed(sample), key):
                self._events.put(report)

    def _on_request(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        request = decode_sample(ActivationRequest, sample, self._drops)
        if request is None:
            return
        # Each requester has its own key (the ACL lets a role put only on its own), so the
        # requester named inside must be the one the key speaks for.
        speaks_for = self._keys.requester_of(key)
        if speaks_for is None or request.requester != speaks_for:
            self._impostors.drop(key, f"a request naming requester {request.requester!r} on "
                                      f"the key of {speaks_for or 'the operator'!r}")
            return
        if speaks_for == OPERATOR or self._genuine(speaks_for, signed(sample), key):
            self._events.put(request)

    def _on_motors(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        command = decode_sample(MotorCommand, sample, self._drops)
        name = self._keys.schema_of(key)
        if command is not None and name is not None:
            if self._lockstep is not None:  # after the report that came before it
                self._events.put(Motors(name, command, signed(sample)))
            else:
                self._gate.submit(name, command, signed(sample))

    def _on_hello(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        hello = decode_sample(SchemaHello, sample, self._drops)
        if hello is not None and self._keys.schema_of(key) == hello.name:
            self._events.put(hello)

    def _on_sim_alive(self, sample: zenoh.Sample) -> None:
        self._events.put(SimAlive(sample.kind == zenoh.SampleKind.PUT))

    def _on_tree_query(self, query: zenoh.Query) -> None:
        if self._tree.park(query):
            self._events.put(RuntimeSignal.TREE_ASKED)

    def _on_clock(self, sample: zenoh.Sample) -> None:
        clock = decode_sample(Clock, sample, self._drops)
        if clock is not None and self._ownership.clock_genuine(sample):
            self._sim_now = clock.stamp
            self._lease.check(clock.stamp, wait=False)  # at every clock (20 ms resolution)
            if self._lockstep is not None and (clock.held or clock.run != self._clock_run):
                self._clock_run = clock.run
                self._events.put(clock)

    def _on_iterated(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        done = decode_sample(IterationDone, sample, self._drops)
        if (done is not None and self._keys.schema_of(key) == done.name
                and self._genuine(done.name, signed(sample), key)):
            self._events.put(done)

    # --- worker -----------------------------------------------------------------------------
    def _handle(self, event: RuntimeEvent) -> None:
        lockstep = self._lockstep
        source = said_by(event)
        if lockstep is not None and source is not None and lockstep.holds_back(source):
            lockstep.keep(source, event)  # until its round ends (jde_runtime.core.lockstep)
            return
        self._dispatch(event)

    def _dispatch(self, event: RuntimeEvent) -> None:
        match event:
            case Alive(name, alive):
                self._roll_call.alive(name, alive, 0)
            case Describe(name, attempt):
                self._roll_call.describe(name, attempt)
            case SchemaHello():
                self._roll_call.hello(event)
            case IterationReport():
                self._handle_report(event)
            case ActivationRequest():
                self._handle_request(event)
            case SimAlive(alive):
                self._ownership.sim_changed(alive)
            case RuntimeSignal.TREE_ASKED:
                self._handle_tree()
            case Motors(name, command, message):
                self._gate.forward(name, command, message)
            case Clock():
                self._handle_clock(event)
            case IterationDone():
                self._handle_iterated(event)

    def _run(self) -> None:
        next_check = time.monotonic()
        while True:
            try:
                event = self._events.get(timeout=self._stale_check)
            except queue.Empty:
                event = None
            if event is RuntimeSignal.STOP:
                return
            try:
                if event is not None:
                    self._handle(event)
                self._lease.check(self._schema_now(), wait=True)  # (no simulator's clock)
                if self._lockstep is not None:
                    self._lockstep.check()
                    self._lockstep.update()
                if time.monotonic() >= next_check:
                    next_check = time.monotonic() + self._stale_check
                    # after a flood of large messages (jde_runtime.plumbing.memory)
                    self._trimmer.maybe()
                    for name in self._ownership.ended():  # the supervisor saw it end
                        self._roll_call.gone(name)
                    self._hierarchy.check_stale(self._schema_now(), time.time(),
                                                self._stale_periods, self._stale_min_wall)
            except Exception:  # one bad event must not stop the runtime
                log.exception("error while handling %s", event or "a check")

    def _schema_now(self) -> float:
        """The schemas' clock as the runtime hears it: the simulator's, else wall time."""
        return time.time() if self._sim_now is None else self._sim_now

    def _handle_report(self, report: IterationReport) -> None:
        self._hierarchy.heard_now(self._schema_now(), time.time())
        self._hierarchy.report(report.name, preconditions=report.preconditions,
                               stamp=report.stamp, wall=time.time(),
                               duration=report.duration_s,
                               reported_state=SchemaState(report.state))

    def _handle_request(self, request: ActivationRequest) -> None:
        # A schema woken now is silent from now on, not since the last report heard.
        self._hierarchy.heard_now(self._schema_now(), time.time())
        try:
            check_name(request.target, "schema name")
            if request.requester != OPERATOR:
                check_name(request.requester, "requester name")
            self._ownership.check_policy(request)
            self._hierarchy.request(request.requester, request.target, request.action,
                                    request.params)
        except (RequestRefused, ValueError) as error:
            self._refused.drop(f"{request.action} of {request.target} by "
                               f"{request.requester or 'operator'}", str(error))

    # --- lockstep ---------------------------------------------------------------------------
    def _handle_clock(self, clock: Clock) -> None:
        assert self._lockstep is not None
        log.debug("lockstep: clock %.3f s (run %d)%s", clock.stamp, clock.run,
                  " held" if clock.held else "")
        self._lockstep.clock(clock.run, clock.stamp, clock.held)

    def _replay(self, event: RuntimeEvent) -> None:
        """An event kept back during a lockstep round, handled at its end."""
        self._dispatch(event)

    def _handle_iterated(self, done: IterationDone) -> None:
        assert self._lockstep is not None
        log.debug("lockstep: %s iterated at %.3f s: %s", done.name, done.stamp, done.iterated)
        self._lockstep.done(done.name, done.run, done.stamp, done.iterated, done.next_stamp)

    def _order(self, name: str, run: int, stamp: float) -> None:
        log.debug("lockstep: %s, iterate at %.3f s (run %d)", name, stamp, run)
        self._publishers[self._keys.schema_iterate(name)].put(
            IterateNow(run=run, stamp=stamp).encode())

    def _grant(self, run: int, until: float | None) -> None:
        log.debug("lockstep: run %d granted until %s", run, "free" if until is None
                  else f"{until:.3f} s")
        self._publishers[self._keys.step_grant].put(
            StepGrant(run=run, until=until or 0.0, free=until is None).encode())

    def _handle_tree(self) -> None:
        self._tree.answer(lambda: tree_reply(self._hierarchy, self._ownership,
                                             self._drops.total, self._lease).encode())

    # --- hierarchy callbacks ------------------------------------------------------------------
    def _notify(self, name: str, state: SchemaState, params: dict[str, Any],
                reason: str) -> None:
        self._arbitrations.forget(name)  # its state or parameters change
        self._tree.changed()
        record = self._hierarchy.schemas.get(name)
        seq = next(self._seq)
        parent = record.parent if record is not None and record.parent is not None else ""
        if record is None or record.alive:
            self._publishers[self._keys.schema_command(name)].put(
                SchemaCommand(state=state.value, params=params, parent=parent,
                              seq=seq, lockstep=self._lockstep is not None).encode())
        kind = record.kind.value if record is not None else SchemaKind.ACTUATION.value
        with self._gate.lock:
            self._publishers[self._keys.state(name)].put(
                StateChange(name=name, state=state.value, kind=kind, parent=parent,
                            reason=reason, wall_time=time.time(), seq=seq).encode())
            self._gate.update_owner()
        log.info("%s → %s (%s)", name, state.value, reason)

    def _ask_parent(self, parent: str, ready: list[str], awake: list[str]) -> str | None:
        remembered = self._arbitrations.recall(parent, ready, awake)
        if remembered is not None:
            return remembered.winner
        request = ArbitrationRequest(parent=parent, ready=ready, awake=awake).encode()
        key = self._keys.schema_arbitrate(parent)
        # Every reply as it comes (default consolidation would keep a late rogue's), and only
        # the one of the parent's own session counts.
        for reply in self._session.get(key, payload=request, timeout=self._arbitration_timeout,
                                       express=True, consolidation=zenoh.ConsolidationMode.NONE):
            if reply.ok is None or not self._ownership.arbitration_reply_ok(parent, reply):
                continue
            try:
                winner = ArbitrationReply.decode(reply.ok.payload.to_bytes()).winner or None
            except MalformedMessage as error:
                self._drops.drop(key, str(error))
                continue
            self._arbitrations.remember(parent, ready, awake, winner)
            return winner
        current = [name for name in awake
                   if self._hierarchy.schemas[name].state is SchemaState.ACTIVE]
        log.warning("%s did not arbitrate among %s in time: keeping %s", parent, ready,
                    current[0] if current else "nobody")
        return current[0] if current else None


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="jde-runtime", description=__doc__.split("\n\n")[0])
    add_zenoh_arguments(parser)
    parser.add_argument("--external-router", action="store_true",
                        help="connect to an existing router (e.g. zenohd) instead of hosting it")
    parser.add_argument("--lockstep", action="store_true",
                        help="schedule every schema iteration and let the simulator (jde-sim "
                             "--lockstep) step only past instants whose iterations are over: "
                             "results that do not depend on the machine's speed")
    parameters.add_params_arguments(parser)
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    setup_logging("jde.runtime", args.verbose)
    stop = stop_on_signals()
    with startup_errors("jde-runtime"):
        settings: ZenohSettings = settings_from_args(args, host_router=not args.external_router)
        keys = Keys(settings.robot)
        config = parameters.apply_overrides(parameters.node_params("runtime", args.params),
                                            args.param, node="runtime")
        set_realtime(int(config["realtime_priority"]), log)  # Zenoh's threads inherit it
        session = open_session(settings, host_router=not args.external_router, stop=stop)
    with session:
        service = RuntimeService(session, keys, config, lockstep=args.lockstep)
        service.start()
        if not args.external_router:
            log.info("hosting the Zenoh router on %s", settings.router)
        stop.wait()
        service.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
