"""Scenarios run one after the other on one started stack: reset the simulator paused, send the
goal, let the world go once Navigation is awake, follow the run in sim time to its record."""

from __future__ import annotations

import contextlib
import math
import queue
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import zenoh

from bringup.composition import SCHEMAS
from bringup.viewing import record_run
from evaluation.outcome import Interrupted, ProgressBar, StackFailed, WorldLost
from evaluation.records import record
from jde_runtime.core.states import SchemaState
from jde_runtime.transport.dispatch import Dispatcher
from jde_runtime.transport.zenoh_session import ZenohSettings, open_session
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import Clock
from navigation.footprint import Footprint
from navigation.run_metrics import RunMetrics
from operator_tools import client
from operator_tools.goal_follower import Goal, GoalTracker, Outcome, new_goal, put_goal
from robot_interface.messages import LaserScan, Pose
from schemas.navigation_messages import GoalResult, NavigationStatus
from simulator.scenario import Scenario
from simulator.sim_messages import SimReset
from supervisor.supervision import Supervisor

READY_WAIT_S = 120.0  # s, wall
GOAL_MARGIN_S = 30.0  # s sim: Navigation's own goal timeout is beyond the scenario's


STALL_S = 20.0  # s, wall without the sim clock advancing → "stalled"
WORLD_ATTEMPTS = 2  # runs of a scenario whose simulator restarts under it


TRACE_WAIT_S = 10.0  # s, wall: Navigation settles the run, then serves its trace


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
        # Clocks, poses, scans and statuses in the order they were sent
        # (jde_runtime.transport.dispatch):
        # a record must not depend on the callbacks' threads. The session keeps the
        # subscribers until it closes.
        inputs = Dispatcher(self.session, lambda subscriber: subscriber)
        for key, kind, message_type in ((keys.pose, "pose", Pose),
                                        (keys.laser, "scan", LaserScan),
                                        (keys.clock, "clock", Clock),
                                        (keys.schema_status(client.NAVIGATION), "status",
                                         NavigationStatus),
                                        (keys.schema_result(client.NAVIGATION), "result",
                                         GoalResult)):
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
        goal = new_goal(*scenario.goal)
        follower.follow(goal)
        goal_id = self.goal_id = goal.goal_id
        follower.started = 0.0
        put_goal(session, self.keys, goal)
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
        self.goal: GoalTracker | None = None  # the goal protocol's view of the run
        self.in_run = False  # a Clock of the new run was seen: poses are of this run
        self.clock = 0.0  # s, sim time of the run
        self.started: float | None = None  # s sim, when the goal was sent
        self.status: NavigationStatus | None = None
        self.outcome: Outcome | str | None = None  # None running, the goal's result, or our
        #                                           reason to stop following it
        self.ended = 0.0

    def follow(self, goal: Goal) -> None:
        self.goal = GoalTracker(goal)

    def feed(self, kind: str, message: Any) -> None:
        if kind == "clock":
            if message.run == self.run:
                self.in_run = True
                self.clock = message.stamp
                if self.goal is not None and self.started is None:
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
        elif kind in ("status", "result") and self.goal is not None:
            events = (self.goal.on_status(message) if kind == "status"
                      else self.goal.on_result(message))
            self.status = self.goal.status
            for event in events:
                if isinstance(event, Outcome):
                    self.end(event, self.status.stamp if self.status else self.clock)
        if (self.outcome is None and self.started is not None
                and self.clock - self.started > self.scenario.timeout_s):
            self.end("timeout", self.clock)

    def end(self, outcome: Outcome | str, stamp: float) -> None:
        self.outcome = outcome
        self.ended = max(stamp, self.clock)

    def duration(self) -> float:
        return max(0.0, self.ended - (self.started or 0.0))

    def verdict(self) -> tuple[bool, str]:
        if not isinstance(self.outcome, Outcome):
            return False, self.outcome or "unknown"
        if not self.outcome.arrived:
            return False, self.outcome.reason or self.outcome.result.value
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
