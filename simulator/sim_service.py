"""The 2-D robot simulator (jde-sim): publishes laser, pose and the sim clock over Zenoh and
drives a differential-drive robot from motor commands.

Zenoh plumbing around :class:`simulator.engine.Simulation`: it publishes Clock, Pose, LaserScan,
Collision, intruder Pose, MoverStates and SimStats; subscribes to the robot's and the intruder's
MotorCommand; answers the map and sim-control queryables; holds the ``sim_alive`` liveliness
token. Zenoh callbacks only enqueue: the simulation thread (the main thread) applies commands,
serves requests and replies to queries.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
import threading
import time
from collections import deque
from typing import Any, TypeVar

import zenoh

from jde_runtime.config.params import (
    ParameterError,
    add_params_arguments,
    apply_overrides,
    node_params,
)
from jde_runtime.config.robot_body import overrides as robot_overrides
from jde_runtime.plumbing.process import set_realtime, setup_logging, stop_on_signals
from jde_runtime.security.identity import ProcessIdentity, ServiceDescription
from jde_runtime.security.sensor_signing import sensor_signer
from jde_runtime.transport.dispatch import Dispatcher, decode_sample
from jde_runtime.transport.zenoh_session import (
    add_zenoh_arguments,
    open_session,
    settings_from_args,
)
from jde_runtime.wire.codec import DropCounter, MalformedMessage, Message
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import Clock, MotorCommand, StepGrant
from maps import MapError
from simulator.engine import SimConfig, Simulation, encode, reset_request
from simulator.freshness import CommandFreshness
from simulator.latency import LatencyTracker
from simulator.map_dirs import add_maps_argument, allowed_map_dirs
from simulator.scenario import ScenarioError, load_scenarios, read_robot
from simulator.sim_clock import Pacer
from simulator.sim_lockstep import WAIT_SLICE_S, StepGate
from simulator.sim_messages import SimReply, SimReset, SimResume, SimStats
from simulator.world_arguments import add_world_arguments

log = logging.getLogger("jde.sim")
M = TypeVar("M", bound=Message)
RATE_UPDATE_STEPS = 10  # physics steps between refreshes of the measured rate in Clock


class MotorInbox:
    """The latest valid command of one base; every arrival feeds the watchdog once."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._latest: MotorCommand | None = None

    def put(self, command: MotorCommand) -> None:
        with self._lock:
            self._latest = command

    def take(self) -> MotorCommand | None:
        with self._lock:
            command, self._latest = self._latest, None
        return command


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="jde-sim", description=__doc__.split("\n\n")[0])
    add_world_arguments(parser)
    add_maps_argument(parser)
    parser.add_argument("--pose", type=float, nargs=3, metavar=("X", "Y", "THETA"),
                        help="start pose, m m rad (default: scenario start or near the "
                             "map centre)")
    parser.add_argument("--laser-beams", type=int, help="beams per scan (params: laser_beams)")
    parser.add_argument("--laser-fov", type=float, metavar="DEG",
                        help="laser field of view, degrees (params: laser_fov_deg)")
    parser.add_argument("--laser-range", type=float, metavar="M",
                        help="laser maximum range, m (params: laser_range)")
    parser.add_argument("--laser-noise", type=float, metavar="M",
                        help="std of the Gaussian range noise, m (params: laser_noise)")
    parser.add_argument("--seed", type=int, help="random seed of the laser noise")
    parser.add_argument("--lockstep", action="store_true",
                        help="step only past the instants the runtime (jde-runtime --lockstep) "
                             "grants, i.e. once every schema due there has iterated; --rate "
                             "then caps the speed (0: as fast as the processes allow)")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    add_zenoh_arguments(parser)
    add_params_arguments(parser)
    return parser


def _initial_request(args: argparse.Namespace) -> SimReset:
    if args.scenario_name and not args.scenario:
        raise ScenarioError("--scenario-name needs --scenario FILE")
    if args.scenario:
        scenarios = load_scenarios(args.scenario)
        if args.scenario_name:
            scenario = scenarios.get(args.scenario_name)
        else:
            scenario = scenarios.scenarios[0]
        return reset_request(args.map or scenario.map_path, tuple(args.pose or scenario.start),
                             scenario.obstacles)
    return reset_request(args.map or "office", tuple(args.pose) if args.pose else None)


def _config(args: argparse.Namespace) -> tuple[SimConfig, dict[str, Any]]:
    params = node_params("simulator", args.params)
    if args.scenario:  # the scenario's robot is the body (an explicit --param still wins)
        params = apply_overrides(params, robot_overrides(read_robot(args.scenario)),
                                 node="simulator")
    params = apply_overrides(params, args.param, node="simulator")
    config = SimConfig.from_params(params, laser_beams=args.laser_beams,
                                   laser_fov_deg=args.laser_fov, laser_range=args.laser_range,
                                   laser_noise=args.laser_noise, seed=args.seed)
    return config, params


def main(argv: list[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    setup_logging("jde.sim", args.verbose)
    try:
        if args.rate < 0:
            raise ValueError(f"--rate must be >= 0, got {args.rate}")
        config, params = _config(args)
        settings = settings_from_args(args)
        keys = Keys(settings.robot)
        request = _initial_request(args)
        outlet = Outlet(keys)
        simulation = Simulation(config, keys, outlet.emit, allowed_map_dirs(args))
        reply = simulation.configure(request)
        if not reply.ok:
            raise ValueError(reply.error)
        stats_period = float(params["stats_period_s"])
        tracker = LatencyTracker(int(params["latency_window"]))
    except (ParameterError, ScenarioError, MapError, ValueError, KeyError, TypeError) as error:
        print(f"jde-sim: error: {error}", file=sys.stderr)
        sys.exit(2)
    log.info("rate %s, dt %.3f s, laser %d beams over %.0f deg, %.1f m", args.rate or "max",
             config.dt, config.laser.beams, config.laser.fov_deg, config.laser.range_max)
    stop = stop_on_signals()
    if 0 < args.rate <= 1:  # paced by the wall clock: it is the robot (see params.yaml)
        set_realtime(int(params["realtime_priority"]), log)  # Zenoh's threads inherit it
    try:
        session = open_session(settings, stop=stop)
    except ConnectionError as error:
        if stop.is_set():
            return
        print(f"jde-sim: error: {error}", file=sys.stderr)
        sys.exit(1)
    try:
        gate = StepGate(float(params["lockstep_wait_s"])) if args.lockstep else None
        SimService(session, simulation, outlet, tracker, args.rate, stats_period, stop,
                   float(params["max_command_age_s"]), gate).run()
    finally:
        session.close()


class Outlet:
    """Where the simulation's messages go: Zenoh publishers once the session is up."""

    def __init__(self, keys: Keys) -> None:
        self.publishers: dict[str, zenoh.Publisher] = {}
        self.on_publish: dict[str, Any] = {}
        # Sensor data are vouched for by the signed clock that follows them, which the schemas
        # check (jde_runtime/security/sensor_signing.py).
        self.signer = sensor_signer(keys)

    def emit(self, key: str, message: Message) -> None:
        publisher = self.publishers.get(key)
        if publisher is None:
            return
        raw = encode(message)
        publisher.put(raw, attachment=self.signer.attachment(key, raw)
                      if self.signer is not None else None)
        hook = self.on_publish.get(key)
        if hook is not None:
            hook(message)


class SimService:
    """The simulation thread with its Zenoh declarations."""

    def __init__(self, session: zenoh.Session, simulation: Simulation, outlet: Outlet,
                 tracker: LatencyTracker, rate: float, stats_period: float,
                 stop: threading.Event, max_command_age_s: float,
                 gate: StepGate | None = None) -> None:
        self.session = session
        self.sim = simulation
        self.keys = simulation.keys
        self.outlet = outlet
        self.tracker = tracker
        self.stats_period = stats_period
        self.stop = stop
        self.pacer = Pacer(rate, sleep=stop.wait)
        # Lockstep with nobody awake: nothing to wait for, yet racing would only flood every
        # subscriber with samples nobody needs; the world goes at --rate, or real time.
        self.idle_pacer = Pacer(rate or 1.0, sleep=stop.wait)
        self.drops = DropCounter(log)
        self.robot_inbox = MotorInbox()
        self.intruder_inbox = MotorInbox()
        self.requests: deque[tuple[str, zenoh.Query]] = deque()
        self.freshness = CommandFreshness(max_command_age_s)
        self.gate = gate  # lockstep: the runtime's grants (None: the clock alone paces)
        self.paused = False  # after a SimReset(paused=True), until a SimResume
        self._wakeup = threading.Event()  # a query arrived: the paused loop serves it
        self._paced_by = self.pacer
        identity = ProcessIdentity()
        # Tells the runtime which session serves the map (schemas accept no other's reply).
        self.description = ServiceDescription(
            name="sim", instance=identity.instance, pid=identity.pid, host=identity.host,
            started=identity.started,
            public_key=outlet.signer.public_key if outlet.signer is not None else "").encode()

    def _on_motors(self, inbox: MotorInbox, sample: zenoh.Sample) -> None:
        arrival = time.perf_counter()
        command = decode_sample(MotorCommand, sample, self.drops)
        if command is not None:
            inbox.put(command)
            if inbox is self.robot_inbox:
                self.tracker.received(command.seq, arrival)

    def _on_query(self, kind: str, query: zenoh.Query) -> None:
        self.requests.append((kind, query))
        self._wakeup.set()
        if self.gate is not None:
            self.gate.wake()

    def _on_grant(self, sample: zenoh.Sample) -> None:
        grant = decode_sample(StepGrant, sample, self.drops)
        if grant is not None and self.gate is not None:
            self.gate.on_grant(grant)

    def _on_runtime(self, sample: zenoh.Sample) -> None:
        if self.gate is not None:
            self.gate.on_runtime(sample.kind == zenoh.SampleKind.PUT)

    def _on_scan(self, scan: Message) -> None:
        self.tracker.published(scan.seq, time.perf_counter())

    def run(self) -> None:
        keys, session = self.keys, self.session
        with contextlib.ExitStack() as entities:
            declare = entities.enter_context
            # Lockstep: no sample is ever shed (the schemas and observers see every one) nor
            # batched (the runtime waits for the held clock).
            options = ({} if self.gate is None else
                       {"congestion_control": zenoh.CongestionControl.BLOCK, "express": True})
            for key in (keys.clock, keys.laser, keys.pose, keys.collision, keys.intruder_pose,
                        keys.movers, keys.sim_stats):
                self.outlet.publishers[key] = declare(session.declare_publisher(key, **options))
            entities.callback(self.outlet.publishers.clear)
            self.outlet.on_publish[keys.laser] = self._on_scan
            # In arrival order: a grant is handled after the command forwarded before it.
            commands = Dispatcher(session, declare)
            commands.add(keys.motors, lambda s: self._on_motors(self.robot_inbox, s))
            commands.add(keys.intruder_motors, lambda s: self._on_motors(self.intruder_inbox, s))
            if self.gate is not None:
                commands.add(keys.step_grant, self._on_grant)
            declare(session.declare_queryable(keys.map, lambda q: self._on_query("map", q)))
            declare(session.declare_queryable(keys.sim_control,
                                              lambda q: self._on_query("control", q)))
            declare(session.declare_queryable(keys.sim_resume,
                                              lambda q: self._on_query("resume", q)))
            if self.gate is not None:
                declare(session.liveliness().declare_subscriber(
                    keys.runtime_alive, self._on_runtime, history=True))
            declare(session.declare_queryable(
                keys.sim_describe, lambda q: q.reply(keys.sim_describe, self.description)))
            declare(session.liveliness().declare_token(keys.sim_alive))
            log.info("simulating robot %r (keys under %s)", keys.robot, keys.prefix)
            self._loop()

    def _loop(self) -> None:
        sim, stop = self.sim, self.stop
        self.pacer.rebase(sim.time)
        next_stats = time.perf_counter() + self.stats_period
        steps = 0
        while not stop.is_set():
            while self.requests:
                self._serve(*self.requests.popleft())
            if self.paused:
                self._wakeup.wait(WAIT_SLICE_S)
                self._wakeup.clear()
                continue
            if self.gate is not None and not self.gate.may_step(sim.run, sim.time):
                # Announce the hold once: the runtime then schedules this instant's iterations.
                if self.gate.holding(sim.run, sim.time):
                    self.outlet.emit(self.keys.clock, Clock(
                        stamp=sim.time, rate=sim.measured_rate, run=sim.run, held=True))
                self.gate.wait()
                continue
            now = time.monotonic()
            self.freshness.at(sim.time, now)
            command = self.robot_inbox.take()
            if command is not None:
                if self.freshness.fresh(command, now):
                    sim.command(command)
                else:
                    self.drops.drop(self.keys.motors, f"stale command of {command.source} "
                                    f"(stamp {command.stamp:.2f} s, now {sim.time:.2f} s)")
            command = self.intruder_inbox.take()
            if command is not None:
                sim.command(command, intruder=True)
            sim.periodic_clock = self._idle()
            sim.step()
            pacer = self._pacer()
            pacer.pace(sim.time)
            steps += 1
            if steps % RATE_UPDATE_STEPS == 0:
                sim.measured_rate = pacer.measured_rate()
                now = time.perf_counter()
                if now >= next_stats:
                    next_stats = now + self.stats_period
                    self._publish_stats()

    def _idle(self) -> bool:
        """Whether nobody gates the steps: no lockstep, or lockstep with nobody to wait for."""
        return self.gate is None or self.gate.idle(self.sim.run)

    def _pacer(self) -> Pacer:
        """The pacer for the next step: the idle one while lockstep has nobody to wait for."""
        pacer = self.idle_pacer if self.gate is not None and self._idle() else self.pacer
        if pacer is not self._paced_by:
            self._paced_by = pacer
            pacer.rebase(self.sim.time)
        return pacer

    def _publish_stats(self) -> None:
        p50, p99, samples = self.tracker.percentiles()
        self.outlet.emit(self.keys.sim_stats, SimStats(
            stamp=self.sim.time, rate=self.sim.measured_rate, steps=self.sim.steps,
            command_latency_p50_ms=p50, command_latency_p99_ms=p99,
            command_latency_samples=samples))

    def _serve(self, kind: str, query: zenoh.Query) -> None:
        try:
            if kind == "map":
                query.reply(self.keys.map, self.sim.grid_message().encode())
            elif kind == "resume":
                query.reply(self.keys.sim_resume, self._resume(query).encode())
            else:
                reply = self._control(query)
                query.reply(self.keys.sim_control, reply.encode())
        except zenoh.ZError as error:
            log.warning("could not reply to a %s query: %s", kind, error)
        finally:
            query.drop()

    def _request(self, query: zenoh.Query, message_type: type[M], key: str) -> M | SimReply:
        """The query's request, or the reply refusing a payload that is not one (counted in the
        drops)."""
        raw = query.payload.to_bytes() if query.payload is not None else b""
        try:
            return message_type.decode(raw)
        except MalformedMessage as error:
            self.drops.drop(key, str(error))
            return SimReply(ok=False, error=f"bad {message_type.__name__}: {error}",
                            run=self.sim.run, map_version=self.sim.map_version)

    def _control(self, query: zenoh.Query) -> SimReply:
        request = self._request(query, SimReset, self.keys.sim_control)
        if isinstance(request, SimReply):
            return request
        try:
            reply = self.sim.configure(request)
        except Exception as error:  # one request must never stop the simulation
            log.exception("reset request failed")
            return SimReply(ok=False, error=f"reset failed: {type(error).__name__}: {error}"[:1000],
                            run=max(self.sim.run, 0), map_version=self.sim.map_version)
        if reply.ok:
            if self.outlet.signer is not None:
                # Its readers hold the reset's poses until a clock lists them (sensor_gate.py):
                # this one, not the next instant's, which waits for a resume when paused.
                self.sim.publish_clock()
            self.paused = request.paused
            self._paced_by.rebase(self.sim.time)
            # Commands sent for the previous run must not drive the new one.
            self.robot_inbox.take()
            self.intruder_inbox.take()
        else:
            log.warning("refused reset: %s", reply.error)
        return reply

    def _resume(self, query: zenoh.Query) -> SimReply:
        request = self._request(query, SimResume, self.keys.sim_resume)
        if isinstance(request, SimReply):
            return request
        if request.run != self.sim.run:
            return SimReply(ok=False, error=f"run {request.run} is not the current run "
                            f"{self.sim.run}", run=self.sim.run)
        self.paused = False
        self._paced_by.rebase(self.sim.time)
        return SimReply(ok=True, run=self.sim.run, map_version=self.sim.map_version)


if __name__ == "__main__":
    main()
