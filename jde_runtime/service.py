"""jde-runtime: tracks every schema process, routes activation and runs action selection.

One worker thread owns the :class:`~jde_runtime.hierarchy.Hierarchy`; Zenoh callbacks only
queue what they hear. By default the runtime hosts the Zenoh router itself (no separate
binary); ``--external-router`` makes it a client of a running ``zenohd`` instead.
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

from jde_runtime import params as parameters
from jde_runtime.arbitration_memory import ArbitrationMemory
from jde_runtime.authenticity import Signed, signed
from jde_runtime.dispatch import Dispatcher, decode_sample
from jde_runtime.hierarchy import Hierarchy, RequestRefused
from jde_runtime.identity import Owner, SchemaHello
from jde_runtime.lockstep import Lockstep
from jde_runtime.memory import Trimmer
from jde_runtime.motor_lease import MotorLease
from jde_runtime.ownership import Ownership
from jde_runtime.process import (
    set_realtime,
    setup_logging,
    startup_errors,
    stop_on_signals,
)
from jde_runtime.protocol import (
    OPERATOR,
    ActivationRequest,
    ArbitrationReply,
    ArbitrationRequest,
    Clock,
    IterateNow,
    IterationDone,
    IterationReport,
    Keys,
    MotorCommand,
    SchemaCommand,
    StateChange,
    StepGrant,
    check_name,
)
from jde_runtime.publishers import Publishers
from jde_runtime.query_budget import QueryBudget
from jde_runtime.states import SchemaKind, SchemaState
from jde_runtime.tree import TreeAnswers, tree_reply
from jde_runtime.wire import DropCounter, MalformedMessage
from jde_runtime.zenoh_session import (
    ZenohSettings,
    add_zenoh_arguments,
    open_session,
    settings_from_args,
)

log = logging.getLogger("jde.runtime")

STOP = MotorCommand(v=0.0, w=0.0, source="runtime").encode()
DESCRIBE_ATTEMPTS = 5  # quick attempts (a schema describes itself as soon as it is up)...
DESCRIBE_RETRY_S = 0.2
DESCRIBE_BACKOFF_S = (1.0, 30.0)  # ...then, while its token is held, slower ones, doubling
#   (a schema starting on a loaded machine can answer seconds late; it must not be left out
#   for good, and a token nobody stands behind must not keep the worker busy)


class RuntimeService:
    """The runtime's Zenoh side: subscriptions, queryables and the worker thread."""

    def __init__(self, session: zenoh.Session, keys: Keys, settings: dict[str, Any],
                 lockstep: bool = False) -> None:
        self._session = session
        self._keys = keys
        self._arbitration_timeout = float(settings["arbitration_timeout_s"])
        self._describe_timeout = float(settings["dead_after_s"])
        self._stale_periods = float(settings["stale_periods"])
        self._stale_min_wall = float(settings["stale_min_wall_s"])
        self._stale_check = float(settings["stale_check_s"])
        self._sim_now: float | None = None  # latest sim clock stamp (None: no simulator)
        self._tokens: set[str] = set()  # schema names whose liveliness token is held
        self._events: queue.Queue[tuple[Any, ...]] = queue.Queue()
        self._drops = DropCounter(log)
        # Commands of a schema that just lost the motors are normal during a handover.
        self._gated = DropCounter(log, what="motor command of a non-owner", level=logging.DEBUG)
        # A parent retries a wake until the child is back: one line per kind every 5 s.
        self._refused = DropCounter(log, what="refused request")
        self._seq = itertools.count(1)
        # Which process owns each schema name (and the simulator): jde_runtime/ownership.py.
        self._ownership = Ownership(session, keys, self._drops,
                                    lambda key, raw: self._publishers[key].put(raw))
        self._owners = self._ownership.schemas
        self._impostors = self._ownership.refused  # messages refused for their sender
        self._hierarchy = Hierarchy(self._notify, self._ask_parent)
        self._arbitrations = ArbitrationMemory()  # parents' answers, asked once each
        # Lockstep: this worker schedules every iteration and grants the simulator its steps;
        # motor commands then go through the worker too, in arrival order (jde_runtime.lockstep).
        self._lockstep = Lockstep(self._hierarchy, self._order, self._grant,
                                  self._hierarchy.mark_stale,
                                  float(settings["lockstep_wait_s"]),
                                  replay=self._replay) if lockstep else None
        self._clock_run = -1  # run of the latest clock (lockstep hears each new run)
        self._motor_owner: str | None = None
        # Motor commands bypass the worker, which may be waiting for a parent's arbitration:
        # each is forwarded at once on Zenoh's thread (the hosted router's), which must never
        # wait. So the forwarded put sheds instead of blocking (a simulator that does not read
        # gets the next, fresher command), and while the worker holds the lock the command
        # goes to a thread of its own instead. (That thread for every command cost a wake-up:
        # 0.30-0.35 ms p50 from reception to forwarding, against 0.13-0.14 ms at once, with
        # the motor path at a real-time priority.) The lock makes "publish a state change +
        # change the owner" atomic with respect to forwarding, so no command of a schema is
        # forwarded after it was published non-ACTIVE.
        self._motor_lock = threading.Lock()
        # In lockstep a silent driver stops the world too: no lease (jde_runtime.motor_lease).
        # Its stop sheds rather than blocks: the lease is checked on Zenoh's thread.
        self._lease = MotorLease(float(settings["lease_periods"]), self._motor_lock,
                                 lambda: self._forwarded.put(STOP), enabled=not lockstep)
        self._motor_queue: queue.Queue[tuple[str, MotorCommand, Signed] | None] = queue.Queue()
        self._forwarder = threading.Thread(target=self._forward_motors, name="runtime-motors",
                                           daemon=True)
        self._worker = threading.Thread(target=self._run, name="runtime-worker", daemon=True)
        self._entities = contextlib.ExitStack()  # every declared entity, undeclared at stop
        self._publishers = Publishers(session, self._entities)
        self._tree = TreeAnswers(keys.runtime_tree, budget=QueryBudget(  # in batches, and
            float(settings["tree_queries_per_s"])))  # per role (jde_runtime/query_budget.py)
        self._trimmer = Trimmer()

    # --- lifecycle ------------------------------------------------------------------------
    def start(self) -> None:
        keys, session = self._keys, self._session
        # Same priority as the state changes, so observers see both streams in decision order.
        declare = self._entities.enter_context
        self._motors = self._publishers[keys.motors]
        self._forwarded = declare(session.declare_publisher(
            keys.motors, congestion_control=zenoh.CongestionControl.DROP, express=True))
        # What a schema says during an iteration: report, requests, motor command and
        # (lockstep) IterationDone, handled in that order (jde_runtime.dispatch).
        inputs = Dispatcher(session, declare)
        inputs.add(keys.any_schema_report, self._on_report)
        inputs.add(keys.any_runtime_request, self._on_request)
        inputs.add(keys.any_schema_motors, self._on_motors)
        if self._lockstep is not None:
            inputs.add(keys.any_schema("iterated"), self._on_iterated)
        inputs.add(keys.any_schema("hello"), self._on_hello)
        inputs.add(keys.clock, self._on_clock)
        declare(session.liveliness().declare_subscriber(keys.sim_alive, self._on_sim_alive,
                                                        history=True))
        for tree in (keys.runtime_tree, f"{keys.runtime_tree}/*"):  # common key, roles' lanes
            declare(session.declare_queryable(tree, self._on_tree_query))
        declare(session.liveliness().declare_subscriber(keys.any_schema_alive, self._on_alive,
                                                        history=True))
        declare(session.liveliness().declare_token(keys.runtime_alive))
        self._worker.start()
        self._forwarder.start()
        log.info("runtime up for robot %r%s", keys.robot,
                 " in lockstep" if self._lockstep is not None else "")

    def stop(self) -> None:
        self._events.put(("stop",))
        self._motor_queue.put(None)
        self._worker.join(timeout=2.0)
        self._forwarder.join(timeout=2.0)
        self._entities.close()

    # --- Zenoh callbacks: queue only --------------------------------------------------------
    def _on_alive(self, sample: zenoh.Sample) -> None:
        name = self._keys.schema_of(str(sample.key_expr))
        if name is None:
            self._drops.drop(str(sample.key_expr), "not a schema liveliness key")
            return
        self._events.put(("alive", name, sample.kind == zenoh.SampleKind.PUT, 0))

    def _genuine(self, name: str, message: Signed, key: str) -> bool:
        """Whether ``message`` comes from the process that owns ``name`` (its MAC and sequence
        number: jde_runtime/authenticity.py); if not, it is counted as an impostor's."""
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
                self._events.put(("report", report))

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
            self._events.put(("request", request))

    def _on_motors(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        command = decode_sample(MotorCommand, sample, self._drops)
        name = self._keys.schema_of(key)
        if command is not None and name is not None:
            if self._lockstep is not None:  # after the report that came before it
                self._events.put(("motors", name, command, signed(sample)))
            elif not self._forward(name, command, signed(sample), wait=False):
                self._motor_queue.put((name, command, signed(sample)))

    def _on_hello(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        hello = decode_sample(SchemaHello, sample, self._drops)
        if hello is not None and self._keys.schema_of(key) == hello.name:
            self._events.put(("hello", hello))

    def _on_sim_alive(self, sample: zenoh.Sample) -> None:
        self._events.put(("sim", sample.kind == zenoh.SampleKind.PUT))

    def _on_tree_query(self, query: zenoh.Query) -> None:
        if self._tree.park(query):
            self._events.put(("tree",))

    def _on_clock(self, sample: zenoh.Sample) -> None:
        clock = decode_sample(Clock, sample, self._drops)
        if clock is not None and self._ownership.clock_genuine(sample):
            self._sim_now = clock.stamp
            self._lease.check(clock.stamp, wait=False)  # at every clock (20 ms resolution)
            if self._lockstep is not None and (clock.held or clock.run != self._clock_run):
                self._clock_run = clock.run
                self._events.put(("clock", clock))

    def _on_iterated(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        done = decode_sample(IterationDone, sample, self._drops)
        if (done is not None and self._keys.schema_of(key) == done.name
                and self._genuine(done.name, signed(sample), key)):
            self._events.put(("iterated", done))

    # --- worker -----------------------------------------------------------------------------
    def _handle(self, event: tuple[Any, ...]) -> None:
        kind = event[0]
        lockstep = self._lockstep
        if lockstep is not None and kind in ("report", "request", "motors"):
            source = event[1] if kind == "motors" else (
                event[1].name if kind == "report" else event[1].requester)
            if lockstep.holds_back(source):  # until its round ends (jde_runtime.lockstep)
                lockstep.keep(source, event)
                return
        self._handlers[kind](*event[1:])

    def _run(self) -> None:
        self._handlers = {
            "alive": self._handle_alive,
            "describe": self._handle_describe,
            "hello": self._handle_hello,
            "report": self._handle_report,
            "request": self._handle_request,
            "sim": self._ownership.sim_changed,
            "tree": self._handle_tree,
            "motors": self._forward,
            "clock": self._handle_clock,
            "iterated": self._handle_iterated,
        }
        next_check = time.monotonic()
        while True:
            try:
                event = self._events.get(timeout=self._stale_check)
            except queue.Empty:
                event = None
            if event is not None and event[0] == "stop":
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
                    self._trimmer.maybe()  # after a flood of large messages (jde_runtime.memory)
                    for name in self._ownership.ended():  # the supervisor saw it end
                        self._gone(name)
                    self._hierarchy.check_stale(self._schema_now(), time.time(),
                                                self._stale_periods, self._stale_min_wall)
            except Exception:  # one bad event must not stop the runtime
                log.exception("error while handling %s", event[0] if event else "a check")

    def _schema_now(self) -> float:
        """The schemas' clock as the runtime hears it: the simulator's, else wall time."""
        return time.time() if self._sim_now is None else self._sim_now

    def _handle_alive(self, name: str, alive: bool, _attempt: int) -> None:
        if alive:
            self._tokens.add(name)
            self._handle_describe(name, 0)
        else:
            self._tokens.discard(name)
            log.warning("schema %s is gone (liveliness lost)", name)
            self._owners.release(name)
            self._gone(name)

    def _gone(self, name: str) -> None:
        self._arbitrations.forget(name)
        self._hierarchy.died(name)

    def _handle_hello(self, hello: SchemaHello) -> None:
        owner = self._owners.get(hello.name)
        if owner is None or owner.instance != hello.instance:
            self._settle(hello.name, self._ownership.describe(hello.name,
                                                              self._describe_timeout))

    def _handle_describe(self, name: str, attempt: int) -> None:
        if attempt and (name not in self._tokens or self._owners.get(name) is not None):
            return  # a retry, but gone meanwhile or described (by a hello) meanwhile
        found = self._ownership.describe(name, self._describe_timeout)
        if self._settle(name, found) is not None:
            return
        if attempt + 1 < DESCRIBE_ATTEMPTS:
            delay = DESCRIBE_RETRY_S
        else:
            first, longest = DESCRIBE_BACKOFF_S
            delay = min(first * 2 ** (attempt + 1 - DESCRIBE_ATTEMPTS), longest)
            if attempt + 1 == DESCRIBE_ATTEMPTS:
                log.error("schema %s holds a liveliness token but has not described itself; "
                          "asking again after %g s, then less and less often", name, delay)
        timer = threading.Timer(delay, self._events.put,
                                args=(("describe", name, attempt + 1),))
        timer.daemon = True
        timer.start()

    def _settle(self, name: str, candidates: list[Owner]) -> Owner | None:
        """The first process to describe itself under ``name`` owns it; a new owner is a
        (re)appearance in the hierarchy."""
        claim = self._ownership.settle(name, candidates)
        owner = claim.owner
        if claim.replaced is not None:  # a vouched process took the name: a restart
            self._hierarchy.died(name)
        if claim.new:
            self._arbitrations.forget(name)
        if claim.new and owner is not None and owner.description is not None:
            description = owner.description
            log.info("schema %s (%s, period %.3f s, %s) is alive", name, description.kind,
                     description.period, owner.label())
            self._hierarchy.heard_now(self._schema_now(), time.time())
            resume = (description.suspended and description.parent == OPERATOR
                      and SchemaState(description.state).awake)
            self._hierarchy.appeared(name, SchemaKind(description.kind), description.period,
                                     description.params, tuple(description.requires), resume)
        return owner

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

    def _forward_motors(self) -> None:
        while (item := self._motor_queue.get()) is not None:
            self._forward(*item)

    def _forward(self, name: str, command: MotorCommand, message: Signed,
                 wait: bool = True) -> bool:
        """Forward ``name``'s command if it owns the motors; False (nothing done) when not
        ``wait``ing and the worker holds the motor lock."""
        if not self._genuine(name, message, self._keys.schema_motors(name)):
            return True
        if not self._motor_lock.acquire(blocking=wait):
            return False
        try:
            if name != self._motor_owner:
                self._gated.drop(self._keys.schema_motors(name),
                                 f"{name} does not own the motors")
                return True
            self._lease.renew(name, self._schema_now())
            (self._motors if wait else self._forwarded).put(MotorCommand(
                v=command.v, w=command.w, source=name, stamp=command.stamp,
                seq=command.seq).encode())
            return True
        finally:
            self._motor_lock.release()

    # --- lockstep ---------------------------------------------------------------------------
    def _handle_clock(self, clock: Clock) -> None:
        assert self._lockstep is not None
        log.debug("lockstep: clock %.3f s (run %d)%s", clock.stamp, clock.run,
                  " held" if clock.held else "")
        self._lockstep.clock(clock.run, clock.stamp, clock.held)

    def _replay(self, event: tuple[Any, ...]) -> None:
        """An event kept back during a lockstep round, handled at its end."""
        self._handlers[event[0]](*event[1:])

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
        with self._motor_lock:
            self._publishers[self._keys.state(name)].put(
                StateChange(name=name, state=state.value, kind=kind, parent=parent,
                            reason=reason, wall_time=time.time(), seq=seq).encode())
            self._update_motor_owner()
        log.info("%s → %s (%s)", name, state.value, reason)

    def _update_motor_owner(self) -> None:
        """Called with the motor lock held."""
        owner = self._hierarchy.motor_owner()
        if owner == self._motor_owner:
            return
        held = self._hierarchy.held_by()
        log.log(logging.WARNING if held else logging.INFO, "motors: %s → %s%s",
                self._motor_owner or "nobody", owner or "nobody",
                f" (held still: {held})" if held else "")
        self._motor_owner = owner
        period = self._hierarchy.schemas[owner].period if owner is not None else 0.0
        self._lease.grant(owner, period, self._schema_now())
        if owner is None:
            # Nobody drives any more: stop the robot instead of letting it coast on the
            # last command until the simulator's watchdog fires.
            self._motors.put(STOP)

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
    parser = argparse.ArgumentParser(
        prog="jde-runtime",
        description="The JDE runtime: tracks schema processes over Zenoh liveliness, routes "
                    "wake/sleep/modulation from parents to children, runs the per-level "
                    "action selection and gates motor commands. By default it hosts the "
                    "Zenoh router on --router's endpoint.")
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
