"""``jde up``: the whole stack on this machine, no Docker.

Starts the runtime (hosting the Zenoh router unless ``--external-router``), the simulator and
every navigation schema as separate processes, prefixes their output with the process name,
prints a one-line health summary now and then, reports a dying process loudly and, on
Ctrl-C, stops all of them (nothing is left running). With ``--goal X Y`` it also sends the
robot to a destination once the stack is up, follows the run and, with ``--figure``, draws
the paper's Fig. 5 of it.

Exit status: 0 stopped normally, 1 a process died on its own, 2 bad arguments.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import threading
import time
from pathlib import Path

import zenoh

from bringup import ros2_parts, secure, viewing
from bringup.composition import PRELOAD, SCHEMAS, StackOptions, add_stack_arguments, stack_specs
from jde_runtime.config import params as parameters
from jde_runtime.plumbing.process import setup_logging, stop_on_signals
from jde_runtime.security import acl
from jde_runtime.security.credentials import InsecureFile
from jde_runtime.transport.zenoh_session import (
    ZenohSettings,
    add_zenoh_arguments,
    check_endpoint,
    open_session,
    settings_from_args,
)
from jde_runtime.wire.keys import Keys, check_name
from jde_runtime.wire.runtime_messages import TreeReply
from maps import MapError, load_map, resolve_map_path
from operator_tools import client
from operator_tools.client import schema_condition
from operator_tools.command_line import OneLineParser, finite, non_negative
from operator_tools.goal_follower import Feedback, GoalFollower, Outcome
from schemas.navigation_messages import NavigationPhase, NavigationStatus, RunResult
from simulator.scenario import ScenarioError, load_scenarios
from simulator.sim_messages import SimReset, SimStats
from simulator.world_arguments import add_world_arguments
from supervisor.supervision import Child, ProcessSpec, Supervisor

READY_WAIT_S = 120.0  # s, wall: first start compiles numba kernels; report what is missing
TRACE_WAIT_S = 5.0  # s, wall: Navigation settles the run, then serves its trace
EXIT_OK, EXIT_DIED, EXIT_USAGE = 0, 1, 2
EXIT_FAILED = 1  # --once: the run did not arrive


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="jde", description="jde-nav user commands.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND",
                                     parser_class=OneLineParser)
    up = commands.add_parser(
        "up", help="start the whole stack locally (runtime, simulator, schemas)",
        description="Start the runtime (hosting the Zenoh router on --router unless "
                    "--external-router), the simulator and the navigation schemas "
                    f"({', '.join(SCHEMAS)}) as separate processes. Their output is "
                    "prefixed with the process name; a health line is printed every "
                    "--health-period seconds; a process that dies is reported loudly. "
                    "Ctrl-C stops everything. Then operate it with jde-ctl. With --ros2 robot "
                    "a ROS 2 robot takes the simulator's place.",
        epilog="example: jde up --map office --goal 36 12 --figure run.png")
    add_zenoh_arguments(up)
    up.add_argument("--external-router", action="store_true",
                    help="use a running router (e.g. zenohd) instead of hosting one")
    add_world_arguments(up, rate_default=None)
    up.add_argument("--lockstep", action="store_true",
                    help="lockstep: the simulator steps past an instant only once every schema "
                         "due there has iterated (and its command reached it), so the run does "
                         "not depend on the machine's speed; as fast as the processes allow "
                         "unless --rate caps it")
    up.add_argument("--intruder", nargs=3, type=finite, metavar=("X", "Y", "THETA"),
                    help="add the teleoperated intruder robot here (drive it with "
                         "`jde-ctl teleop`)")
    up.add_argument("--goal", nargs=2, type=finite, metavar=("X", "Y"),
                    help="once the stack is up, send the robot to X Y and follow the run")
    up.add_argument("--figure", metavar="FILE.png",
                    help="with --goal: draw Fig. 5 of the run to FILE.png when it ends")
    up.add_argument("--once", action="store_true",
                    help="with --goal: stop the whole stack when the run ends (exit 0 if the "
                         "robot arrived, 1 if it failed)")
    up.add_argument("--no-sim", action="store_true",
                    help="do not start the simulator (e.g. a real robot publishes the sensors)")
    ros2_parts.add_up_arguments(up)
    up.add_argument("--log-dir", metavar="DIR", type=Path,
                    help="also write each process's output to DIR/NAME.log")
    up.add_argument("--health-period", type=non_negative, default=10.0, metavar="S",
                    help="seconds between health lines (0 = none; default %(default)s)")
    add_stack_arguments(up)
    viewing.add_up_arguments(up)
    return parser


def process_specs(args: argparse.Namespace, options: StackOptions) -> list[ProcessSpec]:
    """The children, each with its role's credentials and the TLS files when asked for."""
    specs = stack_specs(options) + viewing.extra_specs(args) + ros2_parts.extra_specs(args)
    if args.secrets:
        specs = secure.secure_specs(specs, args.secrets)
    return secure.tls_specs(specs, settings_from_args(args, exposure=False).tls)


def own_settings(args: argparse.Namespace) -> ZenohSettings:
    """jde up's own session: the evaluator role (it may reset the simulator: --intruder)."""
    settings = settings_from_args(args, exposure=False)  # validate() checked it, --secrets too
    settings = dataclasses.replace(settings, tls=secure.client_tls(settings.tls))
    return secure.as_role(settings, args.secrets, acl.SIM_CONTROL_ROLE)


def validate(args: argparse.Namespace) -> None:
    """Raise ValueError (one line) for anything that would make a child fail at once."""
    check_endpoint(args.router)
    check_name(args.robot, "robot name")
    secure.check_exposure(args.router, args.secrets, args.insecure)
    if args.scenario_name and not args.scenario:
        raise ValueError("--scenario-name needs --scenario FILE")
    scenario = None
    if args.scenario:
        scenarios = load_scenarios(args.scenario)
        scenario = (scenarios.get(args.scenario_name) if args.scenario_name
                    else scenarios.scenarios[0])
    if args.map:
        resolve_map_path(args.map)
    ros2_parts.validate_up(args)
    if args.goal and not args.no_sim and (args.map or not ros2_parts.drives_robot(args)):
        # The simulator's map is known here: a goal outside it is a usage error, found before
        # anything starts (the watcher checks again against the map the simulator serves).
        occupancy = load_map(args.map or (scenario.map_path if scenario else "office"))
        client.check_goal(*args.goal, occupancy.to_message(0))
    if args.params:
        parameters.load_all(args.params)
    if args.figure and not args.goal:
        raise ValueError("--figure needs --goal X Y")
    if args.no_sim and (args.intruder or args.scenario or args.map):
        raise ValueError("--no-sim excludes --map, --scenario and --intruder")
    if args.secrets and args.insecure:
        raise ValueError("--insecure contradicts --secrets")
    viewing.validate_up(args)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    ros2_robot = ros2_parts.drives_robot(args)
    try:
        validate(args)
        if args.rate is None and not ros2_robot:
            args.rate = 0.0 if args.lockstep else 1.0
        options = StackOptions(
            router=args.router, robot=args.robot, external_router=args.external_router,
            map=args.map, rate=args.rate, scenario=args.scenario,
            scenario_name=args.scenario_name, params=args.params,
            sim=not args.no_sim and not ros2_robot, verbose=args.verbose,
            lockstep=args.lockstep, ros2_robot=ros2_robot)
        specs = process_specs(args, options)
        settings = own_settings(args)
        if args.insecure:  # the children check their exposure too: the user's choice is theirs
            os.environ["JDE_INSECURE"] = "1"
    except (ValueError, InsecureFile, ScenarioError, MapError,
            parameters.ParameterError) as error:
        print(f"jde up: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    setup_logging("jde.up", args.verbose)
    stop = stop_on_signals()
    supervisor = Supervisor(specs, output=sys.stdout, log_dir=args.log_dir,
                            preload=(PRELOAD,),
                            vouchers=secure.vouchers(specs) if args.secrets else None)
    supervisor.start()
    for line in viewing.announce(args):
        supervisor.say(line)

    def on_death(child: Child) -> None:
        supervisor.write(supervisor.death_report(child), stream=sys.stderr)

    watcher = Watcher(args, settings, supervisor, stop)
    watcher.start()
    try:
        supervisor.wait(stop, on_death)
    finally:
        supervisor.say("stopping every process ...")
        watcher.join(timeout=5.0)
        killed = supervisor.stop()
        left = supervisor.alive()
        extra = f" ({', '.join(killed)} had to be killed)" if killed else ""
        supervisor.say(f"stopped{extra}; still running: {', '.join(left) or 'nothing'}")
        supervisor.close_output()
    if supervisor.gave_up:
        print(f"jde up: gave up restarting: {', '.join(supervisor.gave_up)}", file=sys.stderr)
        return EXIT_DIED
    if watcher.error is not None:
        print(f"jde up: error: {watcher.error}", file=sys.stderr)
    if args.once and watcher.outcome is not RunResult.ARRIVED:
        return EXIT_FAILED
    return EXIT_OK


class Watcher(threading.Thread):
    """The Zenoh side of ``jde up`` (its own thread, opened after every child started):
    readiness, health lines, the intruder, and the optional goal."""

    def __init__(self, args: argparse.Namespace, settings: ZenohSettings,
                 supervisor: Supervisor, stop: threading.Event) -> None:
        super().__init__(name="jde-up-watcher", daemon=True)
        self.args = args
        self.settings = settings
        self.keys = Keys(settings.robot, settings.user)  # (its role: its lane of the tree)
        self.supervisor = supervisor
        self.stop = stop
        self.schemas = list(SCHEMAS)
        self.stats: SimStats | None = None
        self.status: NavigationStatus | None = None
        self.outcome: RunResult | None = None  # how the --goal run ended
        self.error: str | None = None  # why the watcher gave up (one line)

    def say(self, message: str) -> None:
        self.supervisor.say(message)

    def run(self) -> None:
        try:
            session = open_session(self.settings, stop=self.stop)
        except ConnectionError:
            return
        try:
            self._watch(session)
        except zenoh.ZError as error:
            if not self.stop.is_set():
                self._give_up(f"lost the stack: {error}")
        except (client.StackError, ValueError) as error:
            self._give_up(str(error))
        except Exception as error:  # the thread must not die silently: --once would hang
            self._give_up(f"watcher failed: {type(error).__name__}: {error}")
            raise
        finally:
            session.close()

    def _give_up(self, reason: str) -> None:
        """Report why the watcher stops; with --once the stack stops too (exit non-zero)."""
        self.error = " ".join(reason.split())[:300]
        self.say(f"error: {self.error}")
        if self.args.once:
            self.outcome = RunResult.FAILED
            self.stop.set()

    def _watch(self, session: zenoh.Session) -> None:
        keys = self.keys
        # Both live as long as the session (closed by run()).
        client.subscribe(session, keys.sim_stats, SimStats, self._on_stats)
        client.subscribe_status(session, keys, self._on_status)
        if not self._wait_ready(session):
            return
        if self.args.intruder:
            self._add_intruder(session)
        run = None
        if self.args.goal:
            x, y = self.args.goal
            client.check_goal(x, y, client.grid(session, keys))
            run = GoalFollower(session, keys).send(x, y)  # follows as long as the session
            self.say(f"goal {run.goal.name}: navigating to ({x:g}, {y:g})")
        period = self.args.health_period
        next_health = time.monotonic() + period if period > 0 else math.inf
        last_phase = ""
        while not self.stop.wait(0.2):
            while run is not None and (event := run.next_event(0.0)) is not None:
                match event:
                    case Feedback(status=status) if status.phase != last_phase:
                        last_phase = status.phase
                        self.say(f"goal {run.goal.name}: {_describe(status)}")
                    case Outcome():
                        self.say(f"goal {run.goal.name}: {_ended(event)}")
                        self._figure(session, run.goal_id)
                        run, self.outcome = None, event.result
                        if self.args.once:
                            self.stop.set()
            if time.monotonic() >= next_health:
                next_health = time.monotonic() + period
                self.say(self._health(session))

    def _wait_ready(self, session: zenoh.Session) -> bool:
        started = time.monotonic()
        next_note = started + 10.0
        while not self.stop.is_set():
            absent = client.missing(session, self.keys, self.schemas, not self.args.no_sim)
            if not absent:
                self.say(f"stack ready in {time.monotonic() - started:.1f} s; router "
                         f"{self.settings.router}, robot {self.keys.robot!r}. Try: jde-ctl "
                         "status | jde-ctl goal X Y --wait | jde-ctl trace --out run.png")
                return True
            now = time.monotonic()
            if now >= next_note:
                self.say(f"still waiting for: {', '.join(absent)}")
                next_note = now + 10.0
            if now - started > READY_WAIT_S:
                self.say(f"WARNING: not ready after {READY_WAIT_S:g} s, missing "
                         f"{', '.join(absent)}; carrying on")
                return True
            self.stop.wait(0.5)
        return False

    def _add_intruder(self, session: zenoh.Session) -> None:
        request = SimReset(intruder=list(self.args.intruder))
        if self.args.scenario:
            scenarios = load_scenarios(self.args.scenario)
            scenario = (scenarios.get(self.args.scenario_name) if self.args.scenario_name
                        else scenarios.scenarios[0])
            request = SimReset(map=scenario.map_path, pose=list(scenario.start),
                                      movers=scenario.obstacles,
                                      intruder=list(self.args.intruder))
        elif self.args.map:
            request = SimReset(map=str(resolve_map_path(self.args.map)),
                                      intruder=list(self.args.intruder))
        reply = client.reset_sim(session, self.keys, request)
        if reply.ok:
            self.say("intruder added: drive it with `jde-ctl teleop`")
        else:
            self.say(f"WARNING: the simulator refused the intruder: {reply.error}")

    def _figure(self, session: zenoh.Session, goal_id: int) -> None:
        if not self.args.figure:
            return
        trace = client.wait_trace(session, self.keys, goal_id, TRACE_WAIT_S, self.stop)
        if trace is None:
            self.say("could not draw the figure: Navigation served no trace of the run")
            return
        try:
            width, height = client.draw_trace(trace, self.args.figure,
                                              client.grid(session, self.keys))
            self.say(f"wrote {self.args.figure} ({width}×{height} px)")
        except (OSError, ValueError) as error:
            self.say(f"could not draw the figure: {error}")

    def _health(self, session: zenoh.Session) -> str:
        up = self.supervisor.alive()
        parts = [f"health: {len(up)}/{len(self.supervisor.children)} processes up"]
        restarts = {name: n for name, n in self.supervisor.restarts.items() if n}
        if restarts:
            parts.append("restarts " + ", ".join(f"{name} {n}" for name, n in restarts.items()))
        if self.supervisor.gave_up:
            parts.append(f"GAVE UP on {', '.join(self.supervisor.gave_up)}")
        reply = client.query_one(session, self.keys.tree, TreeReply,
                                 timeout=1.0)
        if reply is None:
            parts.append("runtime does not answer")
        else:
            parts.append(", ".join(f"{s.name} {schema_condition(s)}"
                                   for s in reply.schemas) or "no schema yet")
            held = f" (held still: {reply.motors_held})" if reply.motors_held else ""
            parts.append(f"motors: {reply.motor_owner or 'nobody'}{held}")
        status = self.status
        if status is not None and status.phase != NavigationPhase.IDLE \
                and not NavigationPhase(status.phase).done:
            parts.append(f"navigation: {_describe(status)} by {status.in_control or '-'}")
        stats = self.stats
        if stats is not None:
            parts.append(f"sim t={stats.stamp:.1f} s ×{stats.rate:.1f}")
        elif not self.args.no_sim:
            parts.append("sim: no stats yet")
        return " | ".join(parts)

    def _on_stats(self, stats: SimStats) -> None:
        self.stats = stats

    def _on_status(self, status: NavigationStatus) -> None:
        self.status = status


def _ended(outcome: Outcome) -> str:
    if outcome.arrived:
        return f"arrived (sim t {outcome.elapsed_s:.1f} s)"
    return f"{outcome.result}: {outcome.reason or '?'} {outcome.message}".rstrip()


def _describe(status: NavigationStatus) -> str:
    if status.phase == "failed":
        return f"failed: {status.reason or '?'} {status.message}".rstrip()
    left = f", {status.distance_left:.1f} m left" if status.distance_left >= 0 else ""
    return f"{status.phase}{left} (sim t {status.elapsed_s:.1f} s)"


if __name__ == "__main__":
    sys.exit(main())
