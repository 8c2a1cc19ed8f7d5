"""jde-eval: run a scenario file on the full multi-process stack, headless, and write one
JSON record per scenario.

The stack (runtime hosting a private router on a free loopback port unless ``--router``,
simulator, every registered schema) is started once; each scenario resets the simulator (map,
start, moving obstacles) paused at t = 0, sends the goal, lets the world go once Navigation
is awake, and follows Navigation's status and the robot's poses in sim time until arrival,
failure or the scenario's ``timeout_s``. By default the stack runs in lockstep
(:mod:`jde_runtime.lockstep`): as fast as the processes allow, and the records do not depend
on the machine's speed or load (``--no-lockstep --rate R``: the clock runs R× real time
whatever the schemas do). ``--workers N`` runs N private stacks side by side, ``--dask``
sends the scenarios to a Dask cluster (:mod:`services.eval_pool`).

Record fields: name, reached, reason ("" when reached; Navigation's failure reason,
"timeout", "missed" = arrived outside success_radius, "stalled" = the sim clock stopped,
"simulator_restarted" = its process started again during the run, or "sim_refused"), time_s
(sim), path_length_m, collisions, min_clearance_m (smallest laser range minus the robot
radius), mean_speed (path / time), peak_speed, vff_fraction (VFF's share
of the time a schema drove), route_length_m (Build-Gradient's reference route, 0 when none),
score (BARN's: success · OT / clip(T, 2·OT, 8·OT), OT = the scenario's optimal_time_s or
the route at 2 m/s; success = reached without collision) and spl (success · route /
max(path, route)); band (the scenario's label) and collisions_standing (contacts that began
while the robot stood still). At the end a summary per band (:mod:`services.eval_records`:
success, contacts, near misses below ``robot.clearance``, time, score).

The JSON file is rewritten (atomically: a temporary file beside it, then a rename) after every
scenario, so it always holds every record finished so far, in scenario order whichever stack
finished it: an interrupted evaluation (Ctrl-C, SIGTERM) or a failed stack keeps them.

Exit status: 0 every scenario ran (whatever its outcome), 1 the stack failed, 2 bad input
(nothing is started then), 130 interrupted.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import math
import os
import queue
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import zenoh

from jde_runtime import acl
from jde_runtime import params as parameters
from jde_runtime.dispatch import Dispatcher
from jde_runtime.files import write_text_atomic
from jde_runtime.process import setup_logging, stop_on_signals
from jde_runtime.protocol import Clock, Keys, LaserScan, Pose
from jde_runtime.robot import ROBOT_NODE, RobotSpec
from jde_runtime.states import SchemaState
from jde_runtime.zenoh_session import ZenohSettings, check_endpoint, open_session
from navigation.footprint import Footprint
from navigation.run_metrics import RunMetrics
from schemas.body import body_footprint
from schemas.messages import NavigationStatus
from services import client, secure
from services.arguments import OneLineParser, non_negative, positive_int
from services.eval_records import format_summary, record, summarize
from services.launch import SCHEMAS, Supervisor
from services.viewing import record_run
from simulator.protocol import SimReset
from simulator.scenario import Scenario, ScenarioError, ScenarioSet, load_scenarios

READY_WAIT_S = 120.0  # s, wall
GOAL_MARGIN_S = 30.0  # s sim: Navigation's own goal timeout is beyond the scenario's
STALL_S = 20.0  # s, wall without the sim clock advancing → "stalled"
WORLD_ATTEMPTS = 2  # runs of a scenario whose simulator restarts under it
TRACE_WAIT_S = 10.0  # s, wall: Navigation settles the run, then serves its trace
EXIT_OK, EXIT_STACK, EXIT_USAGE = 0, 1, 2
EXIT_INTERRUPTED = 130  # as a shell reports a Ctrl-C
REALTIME_RATE = 10.0  # sim s per wall s without lockstep, unless --rate


class WorldLost(RuntimeError):
    """The simulator restarted during a scenario: the scenario's world is gone."""


class StackFailed(RuntimeError):
    """The stack broke during the evaluation (a process died, nothing answers)."""


class Interrupted(StackFailed):
    """Ctrl-C or SIGTERM during the evaluation."""


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="jde-eval",
        description="Run every scenario of SCENARIOS.yaml on the full multi-process stack "
                    "(headless) and write a JSON list, one record per scenario: name, "
                    "reached, reason, time_s, path_length_m, collisions, min_clearance_m, "
                    "mean_speed, peak_speed, vff_fraction, route_length_m, score (BARN's "
                    "formula) and spl. Times are sim seconds.",
        epilog="The JSON is rewritten (atomically) after every scenario: an interrupted run "
               "keeps its finished records. Exit status: 0 every scenario ran, 1 the stack "
               "failed, 2 bad input, 130 interrupted. Scenario file format: see "
               "simulator/scenario.py and scenarios/README.md")
    parser.add_argument("scenarios", metavar="SCENARIOS.yaml", help="scenario file")
    parser.add_argument("--json", required=True, metavar="OUT.json", help="results file")
    parser.add_argument("--lockstep", action=argparse.BooleanOptionalAction, default=True,
                        help="lockstep (default): the world steps past an instant only once "
                             "every schema due there has iterated, as fast as the processes "
                             "allow; the records do not depend on the machine's speed. "
                             "--no-lockstep: the clock runs at --rate whatever the schemas do")
    parser.add_argument("--rate", type=non_negative, default=None,
                        help="sim seconds per wall second (0 = as fast as possible; default "
                             f"0 in lockstep, where it is a cap, else {REALTIME_RATE:g})")
    parser.add_argument("--workers", type=positive_int, default=1, metavar="N",
                        help="run N private stacks side by side (one router each), the "
                             "scenarios shared among them (default %(default)s)")
    parser.add_argument("--dask", metavar="ADDRESS",
                        help="send the scenarios to the Dask scheduler at ADDRESS (each worker "
                             "runs its own stack), or 'local' for a LocalCluster of --workers "
                             "processes; needs the 'dask' extra (pip install 'jde-nav[dask]')")
    parser.add_argument("--png-dir", metavar="DIR", type=Path,
                        help="also draw Fig. 5 of each run to DIR/NAME.png")
    parser.add_argument("--record-dir", metavar="DIR", type=Path,
                        help="also record each scenario's run to DIR/NAME.mcap (jde record)")
    parser.add_argument("--only", action="append", metavar="NAME", default=[],
                        help="run only this scenario (repeatable)")
    parser.add_argument("--router", default=None, metavar="ENDPOINT",
                        help="router endpoint for the private stack (default: a free "
                             "loopback port)")
    parser.add_argument("--robot", default="eval", help="robot name (default %(default)s)")
    parser.add_argument("--params", metavar="FILE", default=os.environ.get("JDE_PARAMS"),
                        help="parameter YAML keyed by node (env JDE_PARAMS)")
    parser.add_argument("--log-dir", metavar="DIR", type=Path,
                        help="keep every process's output in DIR/NAME.log (default: a "
                             "temporary directory, shown when something fails)")
    parser.add_argument("--secrets", metavar="DIR", default=os.environ.get("JDE_SECRETS"),
                        help="run the private stack securely: each process under its role "
                             "from `jde secrets DIR`, jde-eval itself as the evaluator (the "
                             "role that may reset the simulator; env JDE_SECRETS)")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    return parser


def _select(scenarios: ScenarioSet, only: list[str]) -> list[Scenario]:
    if not only:
        return list(scenarios.scenarios)
    return [scenarios.get(name) for name in only]


def main(argv: list[str] | None = None) -> int:
    from services import eval_pool  # it runs this module's Evaluation on each stack

    args = build_parser().parse_args(argv)
    try:
        scenario_set = load_scenarios(args.scenarios)
        selected = _select(scenario_set, args.only)
        router = check_endpoint(args.router) if args.router else None
        if router and (args.workers > 1 or args.dask):
            raise ValueError("--router names one stack's router: not with --workers > 1 "
                             "or --dask")
        if args.dask and args.record_dir:
            raise ValueError("--record-dir records on this machine: not with --dask")
        Keys(args.robot)
        if args.params:
            parameters.load_all(args.params)
        if args.dask:
            eval_pool.check_dask()
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        for directory in (args.png_dir, args.record_dir):
            if directory is not None:
                directory.mkdir(parents=True, exist_ok=True)
        # A bad secrets directory is bad input: each stack uses it as its own (eval_pool).
        secure.as_role(ZenohSettings(robot=args.robot), args.secrets, acl.SIM_CONTROL_ROLE)
    except (ScenarioError, ValueError, parameters.ParameterError) as error:
        print(f"jde-eval: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as error:
        print(f"jde-eval: error: {error.filename}: {error.strerror}", file=sys.stderr)
        return EXIT_USAGE
    setup_logging("jde.eval", args.verbose)
    if not args.verbose:  # stderr belongs to the progress bar
        logging.getLogger("jde").setLevel(logging.WARNING)
    stop = stop_on_signals()
    body = {**parameters.node_params(ROBOT_NODE, args.params), **scenario_set.robot}
    footprint = body_footprint(RobotSpec.from_section(body))
    plan = eval_pool.StackPlan(
        robot=args.robot, lockstep=args.lockstep,
        rate=args.rate if args.rate is not None else (0.0 if args.lockstep else REALTIME_RATE),
        params=args.params, verbose=args.verbose, footprint=footprint, body=scenario_set.robot,
        goal_timeout_s=max(s.timeout_s for s in selected) + GOAL_MARGIN_S, router=router,
        secrets=args.secrets,
        maps=tuple(dict.fromkeys(str(Path(path).parent) for s in selected
                                 for path in (s.map_path, s.known_map_path) if path)))
    results = Results(args.json, selected)
    bar = ProgressBar(len(selected), live=args.workers == 1 and not args.dask)
    try:
        if args.dask:
            code = eval_pool.run_dask(args.dask, plan, selected, args.workers, results.add,
                                      bar, args.png_dir)
        else:
            code = eval_pool.run_workers(plan, selected, args.workers, results.add, bar, stop,
                                         args.png_dir, args.log_dir, args.record_dir)
    finally:
        records = results.ordered()
        _write(args.json, records)  # also when something unexpected raised
    if code == EXIT_OK:
        reached = sum(1 for r in records if r["reached"])
        print(f"jde-eval: {reached}/{len(records)} scenarios reached; wrote {args.json}\n"
              + format_summary(summarize(records, body["clearance"]), body["clearance"]),
              file=sys.stderr)
    elif code == EXIT_INTERRUPTED or stop.is_set():
        print(f"\njde-eval: interrupted during scenario {len(records) + 1}/{len(selected)}; "
              f"kept {len(records)} finished record(s) in {args.json}", file=sys.stderr)
        code = EXIT_INTERRUPTED
    else:
        print(f"jde-eval: kept {len(records)} finished record(s) in {args.json}",
              file=sys.stderr)
    return code


class Results:
    """The records as they arrive (from any thread), written in scenario order each time."""

    def __init__(self, path: str, scenarios: list[Scenario]) -> None:
        self.path = path
        self.count = len(scenarios)
        self._lock = threading.Lock()
        self._records: dict[int, dict[str, Any]] = {}

    def add(self, index: int, record: dict[str, Any]) -> None:
        with self._lock:
            self._records[index] = record
            _write(self.path, self.ordered())

    def ordered(self) -> list[dict[str, Any]]:
        return [self._records[index] for index in sorted(self._records)]


def _write(path: str, records: list[dict[str, Any]]) -> None:
    write_text_atomic(path, json.dumps(records, indent=2) + "\n")


class ProgressBar:
    """A one-line progress bar on stderr (a line per scenario when not a terminal)."""

    WIDTH = 24

    def __init__(self, total: int, stream=sys.stderr,  # noqa: ANN001 - text stream
                 live: bool = True) -> None:
        self.total = total
        self.stream = stream
        self.tty = stream.isatty()
        self.live = live  # one stack: the running scenario's progress too
        self.last = 0.0
        self.done = 0
        self._lock = threading.Lock()

    def update(self, done: int, name: str, detail: str) -> None:
        if not self.tty or not self.live:
            return
        now = time.monotonic()
        if now - self.last < 0.2:
            return
        self.last = now
        filled = round(self.WIDTH * done / self.total)
        bar = "#" * filled + "-" * (self.WIDTH - filled)
        self.stream.write(f"\r[{bar}] {done}/{self.total} {name}: {detail}\x1b[K")
        self.stream.flush()

    def finished(self, record: dict[str, Any]) -> None:
        outcome = "reached" if record["reached"] else f"NOT reached ({record['reason']})"
        with self._lock:
            self.done += 1
            line = (f"[{self.done}/{self.total}] {record['name']}: {outcome} in "
                    f"{record['time_s']:.1f} s, {record['path_length_m']:.1f} m, "
                    f"{record['collisions']} collision(s), score {record['score']:.3f}")
            self.stream.write(("\r" + line + "\x1b[K\n") if self.tty else line + "\n")
            self.stream.flush()


class Evaluation:
    """Runs scenarios one after the other on a started stack."""

    def __init__(self, settings: ZenohSettings, supervisor: Supervisor, footprint: Footprint,
                 png_dir: Path | None, stop: threading.Event) -> None:
        self.settings = settings
        self.keys = Keys(settings.robot)
        self.supervisor = supervisor
        self.footprint = footprint
        self.png_dir = png_dir
        self.stop = stop
        self.inbox: queue.Queue[tuple[str, Any]] = queue.Queue()
        self.world_lost = False  # the simulator restarted since the scenario began
        self.record_dir: Path | None = None  # one MCAP recording per scenario there
        self.goal_id: int | None = None  # of the scenario running (its trace is recorded)
        self.session: zenoh.Session | None = None

    # --- Zenoh callbacks: decode and queue only ------------------------------------------
    def _queue(self, kind: str) -> Callable[[Any], None]:
        def receive(message: Any) -> None:
            if kind == "scan":
                message = self.footprint.scan_clearance(message.ranges_array(),
                                                        message.angle_min,
                                                        message.angle_increment,
                                                        message.range_max)
            self.inbox.put((kind, message))
        return receive

    def open(self) -> None:
        """Connect to the stack and wait until it is ready; StackFailed (Interrupted on a
        signal) when it is not."""
        try:
            self.session = open_session(self.settings, stop=self.stop, wait_s=60.0)
        except ConnectionError as error:
            raise (Interrupted if self.stop.is_set() else StackFailed)(str(error)) from None
        keys = self.keys
        # Clocks, poses, scans and statuses in the order they were sent (jde_runtime.dispatch):
        # a record must not depend on the callbacks' threads. The session keeps the
        # subscribers until it closes.
        inputs = Dispatcher(self.session, lambda subscriber: subscriber)
        for key, kind, message_type in ((keys.pose, "pose", Pose),
                                        (keys.laser, "scan", LaserScan),
                                        (keys.clock, "clock", Clock),
                                        (keys.schema_status(client.NAVIGATION), "status",
                                         NavigationStatus)):
            inputs.add(key, client.decoder(message_type, self._queue(kind)))
        self._wait_ready(self.session)

    def close(self) -> None:
        if self.session is not None:
            self.session.close()
            self.session = None

    def evaluate(self, scenario: Scenario, index: int,
                 bar: ProgressBar | None = None) -> dict[str, Any]:
        """One scenario's record, on the opened stack."""
        if self.stop.is_set():
            raise Interrupted("interrupted")
        assert self.session is not None, "open() first"
        return self._run_with_retry(self.session, scenario, index,
                                    bar or ProgressBar(1, live=False))

    def run(self, scenarios: list[Scenario],
            keep: Callable[[dict[str, Any]], None]) -> list[dict[str, Any]]:
        """Run ``scenarios`` in order, handing each record to ``keep`` as soon as it is
        finished; StackFailed (Interrupted on a signal) ends the run early."""
        self.open()
        try:
            bar = ProgressBar(len(scenarios))
            records = []
            for index, scenario in enumerate(scenarios):
                records.append(self.evaluate(scenario, index, bar))
                keep(records[-1])
                bar.finished(records[-1])
            return records
        finally:
            self.close()

    def _run_with_retry(self, session: zenoh.Session, scenario: Scenario, index: int,
                        bar: ProgressBar) -> dict[str, Any]:
        """The scenario's record; run again from its start when the simulator restarted
        during it (its world was lost), WORLD_ATTEMPTS times at most."""
        for _ in range(WORLD_ATTEMPTS):
            self.world_lost = False
            try:
                return self._run_one(session, scenario, index, bar)
            except WorldLost:
                self._sleep_navigation(session)
        return self._record(scenario, RunMetrics(), False, "sim_restarted",
                            0.0, 0.0)

    def _check_processes(self) -> None:
        """The supervisor restarts what died; the stack fails only when it gives up."""
        for child in self.supervisor.supervise():
            self.world_lost |= child.name == "sim"
        if self.supervisor.gave_up:
            raise StackFailed(f"gave up restarting {', '.join(self.supervisor.gave_up)}")

    def _wait_ready(self, session: zenoh.Session) -> None:
        deadline = time.monotonic() + READY_WAIT_S
        while True:
            self._check_processes()
            absent = client.missing(session, self.keys, SCHEMAS)
            if not absent:
                return
            if self.stop.is_set():
                raise Interrupted("interrupted")
            if time.monotonic() > deadline:
                raise StackFailed(f"not ready after {READY_WAIT_S:g} s: missing "
                                  f"{', '.join(absent)}")
            self.stop.wait(0.3)

    def _sleep_navigation(self, session: zenoh.Session) -> None:
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            if self.stop.is_set():
                # Before a run: stop here. After one: its record is kept; the stack goes down.
                return
            self._check_processes()
            with contextlib.suppress(client.StackError):  # a runtime restarting
                if client.navigation_state(session, self.keys,
                                           self.settings.router) is SchemaState.SLEPT:
                    return
            client.cancel(session, self.keys)
            self.stop.wait(0.2)
        raise StackFailed("Navigation does not go to sleep")

    def _run_one(self, session: zenoh.Session, scenario: Scenario, index: int,
                 bar: ProgressBar) -> dict[str, Any]:
        self._sleep_navigation(session)
        if self.stop.is_set():
            raise Interrupted("interrupted")
        self.goal_id = None
        with record_run(self.settings, self.record_dir, scenario.name, lambda: self.goal_id):
            return self._run_recorded(session, scenario, index, bar)

    def _run_recorded(self, session: zenoh.Session, scenario: Scenario, index: int,
                      bar: ProgressBar) -> dict[str, Any]:
        # The world waits at t = 0 until Navigation has the goal: every run starts alike.
        reply = client.reset_sim(session, self.keys, SimReset(
            map=scenario.map_path, pose=list(scenario.start), movers=scenario.obstacles,
            paused=True, known_map=scenario.known_map_path))
        metrics = RunMetrics()
        if not reply.ok:
            return self._record(scenario, metrics, False, "sim_refused", 0.0, 0.0)
        follower = RunFollower(scenario, reply.run, metrics)
        self._placed(follower)
        goal_id = client.new_goal_id()
        follower.goal_id = self.goal_id = goal_id
        follower.started = 0.0
        client.send_goal(session, self.keys, scenario.goal[0], scenario.goal[1], goal_id)
        self._until_awake(session)
        if not client.resume_sim(session, self.keys, reply.run).ok:
            raise WorldLost(scenario.name)  # another run began meanwhile (a restart)
        last_progress = time.monotonic()
        last_clock = -1.0
        while follower.outcome is None:
            self._check_processes()
            if self.world_lost:
                raise WorldLost(scenario.name)
            if self.stop.is_set():
                raise Interrupted("interrupted")
            try:
                kind, message = self.inbox.get(timeout=0.2)
                follower.feed(kind, message)
            except queue.Empty:
                pass
            if follower.clock > last_clock:
                last_clock, last_progress = follower.clock, time.monotonic()
            elif time.monotonic() - last_progress > STALL_S:
                follower.end("stalled", follower.clock)
            bar.update(index, scenario.name, follower.detail())
        self._sleep_navigation(session)
        reached, reason = follower.verdict()
        route = follower.status.route_m if follower.status is not None else 0.0
        record = self._record(scenario, metrics, reached, reason, follower.duration(), route)
        if self.png_dir is not None:
            self._figure(session, goal_id, self.png_dir / f"{scenario.name}.png")
        return record

    def _until_awake(self, session: zenoh.Session) -> None:
        """Until the runtime has woken Navigation with the goal."""
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            self._check_processes()
            if self.stop.is_set():
                raise Interrupted("interrupted")
            with contextlib.suppress(client.StackError):
                if client.navigation_state(session, self.keys,
                                           self.settings.router).awake:
                    return
            self.stop.wait(0.02)
        raise StackFailed("Navigation does not wake up for the goal")

    def _placed(self, follower: RunFollower) -> None:
        """Until a pose of the new run arrived (the schemas hear it too before the goal);
        messages of the previous run are dropped on the way."""
        deadline = time.monotonic() + 10.0
        while follower.metrics.poses == 0:
            self._check_processes()
            if self.stop.is_set():
                raise Interrupted("interrupted")
            if time.monotonic() > deadline:
                raise StackFailed("no pose from the simulator after the reset")
            with contextlib.suppress(queue.Empty):
                follower.feed(*self.inbox.get(timeout=0.2))

    @staticmethod
    def _record(scenario: Scenario, metrics: RunMetrics, reached: bool, reason: str,
                time_s: float, route_m: float) -> dict[str, Any]:
        return record(scenario, metrics, reached, reason, time_s, route_m)

    def _figure(self, session: zenoh.Session, goal_id: int, path: Path) -> None:
        trace = client.wait_trace(session, self.keys, goal_id, TRACE_WAIT_S, self.stop)
        try:
            if trace is None:
                raise ValueError("Navigation served no trace of the run")
            client.draw_trace(trace, path, client.grid(session, self.keys))
        except (OSError, ValueError) as error:
            print(f"\njde-eval: no figure for {path.stem}: {error}", file=sys.stderr)


class RunFollower:
    """One scenario's run as the messages arrive: metrics, Navigation's verdict, timeout."""

    def __init__(self, scenario: Scenario, run: int, metrics: RunMetrics) -> None:
        self.scenario = scenario
        self.run = run
        self.metrics = metrics
        self.goal_id: int | None = None
        self.in_run = False  # a Clock of the new run was seen: poses are of this run
        self.clock = 0.0  # s, sim time of the run
        self.started: float | None = None  # s sim, when the goal was sent
        self.status: NavigationStatus | None = None
        self.outcome: str | None = None  # None running, else the phase or our reason
        self.ended = 0.0

    def feed(self, kind: str, message: Any) -> None:
        if kind == "clock":
            if message.run == self.run:
                self.in_run = True
                self.clock = message.stamp
                if self.goal_id is not None and self.started is None:
                    self.started = message.stamp
            elif message.run > self.run:
                self.in_run = False
            elif self.in_run and self.outcome is None:  # its runs count from 0 again
                self.end("simulator_restarted", self.clock)
        elif not self.in_run or self.outcome is not None:
            return
        elif kind == "pose":
            self.metrics.add_pose(message.stamp, message.x, message.y, message.v,
                                  message.controller, message.collisions, message.w)
        elif kind == "scan":
            self.metrics.add_clearance(message)
        elif kind == "status" and message.goal_id == self.goal_id:
            self.status = message
            if message.phase in ("arrived", "failed"):
                self.end(message.phase, message.stamp)
        if (self.outcome is None and self.started is not None
                and self.clock - self.started > self.scenario.timeout_s):
            self.end("timeout", self.clock)

    def end(self, outcome: str, stamp: float) -> None:
        self.outcome = outcome
        self.ended = max(stamp, self.clock)

    def duration(self) -> float:
        return max(0.0, self.ended - (self.started or 0.0))

    def verdict(self) -> tuple[bool, str]:
        if self.outcome == "failed":
            assert self.status is not None
            return False, self.status.reason or "failed"
        if self.outcome != "arrived":
            return False, self.outcome or "unknown"
        position = self.metrics.position
        if position is None:
            return False, "no_pose"
        gx, gy = self.scenario.goal
        if math.hypot(position[0] - gx, position[1] - gy) > self.scenario.success_radius:
            return False, "missed"
        return True, ""

    def detail(self) -> str:
        status = self.status
        if status is None:
            return "starting"
        left = f"{status.distance_left:.1f} m left" if status.distance_left >= 0 else "?"
        return f"{status.phase} {left}, t={self.clock - (self.started or 0.0):.0f} s"


if __name__ == "__main__":
    sys.exit(main())
