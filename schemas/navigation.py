"""Navigation (paper, section 3.4): the root actuation schema of the behaviour.

Its destination (``goal_x``, ``goal_y``, with ``goal_id`` naming the goal) is its modulation
parameter; its preconditions hold while the robot is further than ``proximity_threshold``
from it and the goal has not failed. When ACTIVE it captures the map, checks the goal
against it, wakes Build-Gradient, waits for the field of this goal (the done flag), sleeps
Build-Gradient and wakes its drivers (Follow-Gradient, VFF, Give-Way, Recovery) and their
perception (Obstacles); its arbitration goes down the ``priority`` list. While driving it
monitors progress: when the distance left has not fallen for ``replan_after_s`` (the way is
blocked by something the map does not hold), it wakes Build-Gradient again to keep the field
up to date with the obstacles the laser found, and follows the field's revisions. It
reports progress (NavigationStatus) every iteration, fails with a reason (a planner status,
stuck, timeout, no_map, cancelled, simulator_restarted) and records each run as a trace (npz
+ Fig. 5 png) that it also serves as a RunTrace.

Phases of a run: planning → driving → arrived | failed. Arrival makes the preconditions
false, so the runtime sleeps the subtree and stops the motors; so does a failure.

The goal's protocol (operator_tools.goal_follower follows it): the operator puts a
GoalRequest (the goal's uuid and its tag, the goal_id of the wake) right before the wake;
Navigation's status carries the uuid and ``accepted`` once the goal passed its checks on the
map (feedback: distance left, speed, who drives), and each goal ends with one GoalResult
(arrived, failed with its reason, rejected, cancelled, or preempted by a newer goal).
"""

from __future__ import annotations

import math
import time
from typing import Any

from jde_runtime.config.settings import SettingsOf
from jde_runtime.core.schema import Schema
from jde_runtime.core.states import SchemaState
from jde_runtime.wire.runtime_messages import Clock
from maps import OccupancyMap
from navigation.grid import path_length
from robot_interface.messages import OccupancyGrid, Pose
from schemas.field_input import Field
from schemas.navigation_messages import (
    FAILURE_REASONS,
    GRADIENT_STIMULUS,
    FailureReason,
    GoalRequest,
    GoalResult,
    GradientField,
    NavigationPhase,
    NavigationStatus,
    RunTrace,
)
from schemas.navigation_parameters import NavigationSettings
from schemas.navigation_run import Run, distance_left
from schemas.trace import write_trace

GOAL_PARAMS = ("goal_x", "goal_y", "goal_id")
DONE = (NavigationPhase.ARRIVED, NavigationPhase.FAILED)
GOAL_NAMES = 64  # goal requests remembered (tag → uuid) until their wake arrives
MAP_ATTEMPTS = 3  # failed map queries before the goal fails with no_map
POSE_HISTORY = 256  # poses kept between two iterations (20 Hz pose, 0.2 s period: 4)
REWAKE_S = 1.0  # s sim time before a wake request that did not take effect is repeated
DRIVER_REWAKE_S = 0.2  # s sim time: the same for a driver, which the robot waits for


def goal_problem(grid: OccupancyGrid, goal: tuple[float, float]) -> str:
    """A failure reason when the goal is outside the map or on a blocked (occupied or
    unknown) cell, else "". The robot radius is Build-Gradient's business."""
    x, y = goal
    occupancy = OccupancyMap.from_message(grid)
    if not (math.isfinite(x) and math.isfinite(y)) or not occupancy.contains(x, y):
        return "goal_outside_map"
    return "goal_in_obstacle" if occupancy.blocked(x, y) else ""


def failure_reason(status: str) -> str:
    """The NavigationStatus reason of a planner status other than ok."""
    return status if status in FAILURE_REASONS else "unreachable"


class Navigation(Schema):
    node = "navigation"

    settings = SettingsOf(NavigationSettings)

    def setup(self) -> None:
        keys = self.ctx.keys
        # Every pose goes into the trace (20 Hz), not only the latest at each iteration (5 Hz).
        self._pose = self.ctx.subscribe(keys.pose, Pose, history=POSE_HISTORY)
        self._gradient = self.ctx.subscribe(keys.stimulus(GRADIENT_STIMULUS), GradientField)
        self._status_key = keys.schema_status(self.ctx.name)
        self._result_key = keys.schema_result(self.ctx.name)
        self._requests = self.ctx.subscribe(keys.schema_goal(self.ctx.name), GoalRequest,
                                            history=GOAL_NAMES)
        self._names_of: dict[int, str] = {}  # goal tag → uuid of the requests heard
        self._results: list[GoalResult] = []  # ended goals' results, sent after their status
        self._run: Run | None = None
        self._trace: RunTrace | None = None
        self._last_now = 0.0  # s, schema clock at the latest iteration
        self._clock = self.ctx.subscribe(keys.clock, Clock)
        self._last_sim_run = -1  # the simulator's run at the latest iteration (-1: unknown)
        self._reset_from_run: int | None = None  # the run before the latest clock reset
        self.ctx.serve(keys.schema_trace(self.ctx.name), lambda: self._trace)

    @staticmethod
    def _names(listed: str) -> list[str]:
        """The schema names of a comma-separated parameter."""
        return [name.strip() for name in listed.split(",") if name.strip()]

    def _driving(self) -> list[str]:
        """The children woken once the field is built: the drivers and their perception."""
        return self._names(self.settings.drivers) + self._names(self.settings.perception)

    # --- goals ----------------------------------------------------------------------------
    def on_modulate(self, changed: dict[str, Any]) -> None:
        if any(name in changed for name in GOAL_PARAMS):
            self._new_goal()

    def on_wake(self) -> None:
        run, goal_id = self._run, self.settings.goal_id
        if run is None or run.goal_id != goal_id or run.reason == FailureReason.CANCELLED:
            self._new_goal()

    def _new_goal(self) -> None:
        previous = self._run
        if previous is not None:
            if previous.phase not in DONE:
                self._finish(previous, NavigationPhase.FAILED, FailureReason.PREEMPTED,
                             "superseded by a new goal")
            if not previous.written:
                self._write(previous)
            self._send_results()  # the status is the new goal's from now on
        goal_id = self.settings.goal_id
        goal = (self.settings.goal_x, self.settings.goal_y)
        now = self.ctx.now()
        self._run = (Run(goal_id, goal, now, best_at=now, fields_seen=self._gradient.count)
                     if goal_id >= 1 else None)
        if self._run is not None:
            self._name(self._run)
            self.ctx.log.info("goal %d: (%.2f, %.2f)", goal_id, *goal)
            self._check_simulator(None)  # note the simulator run the goal starts in

    def _name(self, run: Run) -> None:
        """The uuid of the run's goal, once its request has been heard. A Navigation that
        restarted has its goal back from the runtime but never heard its request: its
        status and result carry the tag alone."""
        if run.name:
            return
        for request in self._requests.drain():
            self._names_of[request.goal_id] = request.goal
            while len(self._names_of) > GOAL_NAMES:
                del self._names_of[next(iter(self._names_of))]
        run.name = self._names_of.get(run.goal_id, "")

    def required_children(self) -> list[str]:
        return self._driving()  # never drive on with one of them dead or hung

    def on_clock_reset(self) -> None:
        """A new simulation. Reset (its run counts up): the robot is somewhere else, perhaps
        in another world; replan from where it is now (the map and the goal are checked
        again), the trace marks the break. The simulator process started again (its runs
        count from 0 again): its world began anew, the robot teleported to the start; the
        goal fails with that reason (at the next iteration, once the new clock is surely
        here) rather than end in a success it never drove to."""
        run = self._run
        if run is None or run.phase in DONE:
            return
        self._reset_from_run = self._last_sim_run
        now = self.ctx.now()
        run.earlier_s += max(0.0, self._last_now - run.started)
        run.started = run.best_at = now
        run.best_distance = math.inf
        run.recorder.mark_break()
        run.phase, run.map_checked, run.map_failures = NavigationPhase.PLANNING, False, 0
        run.planner_asked, run.gradient, run.field = None, None, None
        run.fields_seen = self._gradient.count
        run.planning_since = time.monotonic()
        self.ctx.log.warning("goal %d: a new simulation began: replanning from the robot's "
                             "pose", run.goal_id)

    def on_sleep(self) -> None:
        run = self._run
        if run is None:
            return
        if run.phase not in DONE:
            self._finish(run, NavigationPhase.FAILED, FailureReason.CANCELLED,
                         "navigation put to sleep")
        if self._results:  # the run's last status before its result (arrival: no iteration)
            self._publish_status(run, self._pose.value, self.ctx.now())
        if not run.written:
            self._write(run)
        self._send_results()

    # --- JDE hooks ------------------------------------------------------------------------
    def preconditions(self) -> bool:
        run, pose = self._run, self._pose.value
        if run is None or run.phase in DONE or pose is None:
            return False
        if math.hypot(run.goal[0] - pose.x,
                      run.goal[1] - pose.y) <= self.settings.proximity_threshold:
            self._finish(run, NavigationPhase.ARRIVED, FailureReason.NONE, "")
            return False
        return True

    def iterate(self) -> None:
        now, run, pose = self.ctx.now(), self._run, self._pose.value
        self._last_now = now
        self._check_simulator(run)
        if run is not None:
            if not run.timed:
                run.started, run.best_at, run.timed = now, now, True
            self._name(run)
            if not run.written:
                for sample in self._pose.drain():
                    if sample.stamp >= run.started:  # not the poses from before the goal
                        run.recorder.add(sample)
            if run.phase not in DONE and run.elapsed(now) > self.settings.goal_timeout_s:
                self._finish(run, NavigationPhase.FAILED, FailureReason.TIMEOUT,
                             f"not reached within {self.settings.goal_timeout_s} s")
            if self.ctx.active and run.phase is NavigationPhase.PLANNING:
                self._plan(run, now)
            elif self.ctx.active and run.phase is NavigationPhase.DRIVING and pose is not None:
                self._drive(run, pose, now)
            if run.phase in DONE and not run.written and self._settled(run, pose, now):
                self._write(run)
        self._publish_status(run, pose, now)

    def arbitrate(self, ready: list[str], awake: list[str]) -> str | None:
        for name in self._names(self.settings.priority):
            if name in ready:
                return name
        if ready:
            return ready[0]
        default = self.settings.default_driver
        return default if default in awake else None

    # --- phases ---------------------------------------------------------------------------
    def _plan(self, run: Run, now: float) -> None:
        # While planning Navigation owns the motors: hold the robot still.
        self.ctx.command_motors(0.0, 0.0, stamp=now)
        for driver in self._driving():
            if self.ctx.child_state(driver) is not SchemaState.SLEPT:
                self.ctx.sleep(driver)
        if time.monotonic() - run.planning_since > self.settings.plan_timeout_s:
            self._finish(run, NavigationPhase.FAILED, FailureReason.TIMEOUT,
                         f"no distance field within {self.settings.plan_timeout_s} s (wall)")
            return
        if not run.map_checked and not self._check_map(run):
            return
        planner = self.settings.planner
        if run.planner_asked is None or (self.ctx.child_state(planner) is SchemaState.SLEPT
                                         and now - run.planner_asked > REWAKE_S):
            self.ctx.wake(planner, goal_x=run.goal[0], goal_y=run.goal[1],
                          goal_id=run.goal_id)
            run.planner_asked = now
        message = self._gradient.value
        if (message is None or message.goal_id != run.goal_id
                or self._gradient.count <= run.fields_seen):
            return
        run.gradient = message
        self.ctx.sleep(planner)
        if message.status != "ok":
            self._finish(run, NavigationPhase.FAILED, failure_reason(message.status),
                         message.message)
            return
        run.field = Field.from_message(message)
        run.route_m = path_length(run.field.route)
        for driver in self._driving():
            self.ctx.wake(driver, goal_id=run.goal_id)
        run.phase, run.message = NavigationPhase.DRIVING, message.message
        run.best_at = now
        pose = self._pose.value
        if pose is not None:
            run.best_distance = distance_left(run.field, pose.x, pose.y, run.goal)
        self.ctx.log.info("goal %d: field built (%s), driving", run.goal_id, message.message)

    def _check_map(self, run: Run) -> bool:
        """Capture the map and check the goal on it; False while it cannot go on."""
        grid = self.ctx.query(self.ctx.keys.map, OccupancyGrid,
                              timeout=self.settings.map_timeout_s)
        if grid is None:
            run.map_failures += 1
            if run.map_failures >= MAP_ATTEMPTS:
                self._finish(run, NavigationPhase.FAILED, FailureReason.NO_MAP,
                             "the map query got no reply")
            return False
        problem = goal_problem(grid, run.goal)
        if problem:
            self._finish(run, NavigationPhase.FAILED, problem,
                         f"goal ({run.goal[0]:.2f}, {run.goal[1]:.2f}) m on map {grid.name}")
            return False
        run.map_checked = run.accepted = True
        return True

    def _drive(self, run: Run, pose: Pose, now: float) -> None:
        asleep = [d for d in self._driving() if self.ctx.child_state(d) is SchemaState.SLEPT]
        if asleep:
            # A driver restarted (or is down): wake it again, at most every REWAKE_S. Until
            # it is back the runtime holds the robot still: that is no lack of progress.
            run.best_at = now
            if run.drivers_asked is None or now - run.drivers_asked >= DRIVER_REWAKE_S - 1e-6 \
                    or now < run.drivers_asked:
                run.drivers_asked = now
                for driver in asleep:
                    self.ctx.wake(driver, goal_id=run.goal_id)
            return
        self._follow_revisions(run, pose, now)
        if run.sensed_at is None and now - run.best_at > self.settings.replan_after_s:
            # No progress: what blocks the way is not in the map. The planner tracks it.
            self.ctx.wake(self.settings.planner, goal_x=run.goal[0], goal_y=run.goal[1],
                          goal_id=run.goal_id)
            run.sensed_at = now
            self.ctx.log.info("goal %d: no progress for %.1f s, replanning with the sensed "
                              "obstacles", run.goal_id, now - run.best_at)
        left = distance_left(run.field, pose.x, pose.y, run.goal)
        if left < run.best_distance - self.settings.stuck_progress:
            run.best_distance, run.best_at = left, now
        elif now - run.best_at > self.settings.stuck_timeout_s:
            self._finish(run, NavigationPhase.FAILED, FailureReason.STUCK,
                         f"{left:.2f} m left, no progress for {now - run.best_at:.1f} s")

    def _follow_revisions(self, run: Run, pose: Pose, now: float) -> None:
        """A newer field of this goal (updated with sensed obstacles): progress is measured
        on it; a longer way round restarts the stuck clock."""
        message = self._gradient.value
        if (message is None or message.goal_id != run.goal_id or message.status != "ok"
                or run.field is None or message.revision <= run.field.revision):
            return
        run.field = Field.from_message(message)  # the trace keeps the reference route
        left = distance_left(run.field, pose.x, pose.y, run.goal)
        if left > run.best_distance:
            run.best_distance, run.best_at = left, now

    def _check_simulator(self, run: Run | None) -> None:
        """Fail the goal when the clock reset was the simulator process starting again."""
        clock = self._clock.value
        if clock is None:
            return
        if (run is not None and run.phase not in DONE and self._reset_from_run is not None
                and 0 <= clock.run <= self._reset_from_run):
            self._finish(run, NavigationPhase.FAILED, FailureReason.SIMULATOR_RESTARTED,
                         "the simulator started again: its world (time, the robot's pose) "
                         "began anew")
        self._reset_from_run = None
        self._last_sim_run = clock.run

    def _finish(self, run: Run, phase: NavigationPhase, reason: str, message: str) -> None:
        """End the run: its outcome, and the goal's one GoalResult."""
        run.phase, run.reason, run.message = phase, reason, message
        run.ended = self.ctx.now()
        self.ctx.log.info("goal %d: %s %s %s", run.goal_id, phase, reason, message)
        self._name(run)
        self._results.append(run.result())

    def _settled(self, run: Run, pose: Pose | None, now: float) -> bool:
        """The robot has stopped after the outcome (so the trace shows any overshoot)."""
        assert run.ended is not None
        slow = pose is None or abs(pose.v) < self.settings.settle_speed
        return slow or now - run.ended > self.settings.settle_s or now < run.ended

    def _write(self, run: Run) -> None:
        run.written = True
        self._trace = run.recorder.message(run.goal_id, run.phase, run.reason, run.gradient)
        stem = f"run-{time.strftime('%Y%m%d-%H%M%S')}-goal{run.goal_id}"
        try:
            path = write_trace(self._trace, self.settings.trace_dir, stem)
        except OSError as error:
            self.ctx.log.error("cannot write the trace of goal %d: %s", run.goal_id, error)
            return
        self.ctx.log.info("goal %d: trace %s (%d samples)", run.goal_id, path,
                          len(run.recorder))

    # --- outputs --------------------------------------------------------------------------
    def _in_control(self) -> str:
        if not self.ctx.active:
            return ""
        for driver in self._names(self.settings.drivers):
            if self.ctx.child_state(driver) is SchemaState.ACTIVE:
                return driver
        return self.ctx.name

    def _publish_status(self, run: Run | None, pose: Pose | None, now: float) -> None:
        if run is None:
            status = NavigationStatus(stamp=now, speed=pose.v if pose else 0.0)
        else:
            status = run.status(pose, now, self._in_control())
        self.ctx.publish(self._status_key, status)
        self._send_results()

    def _send_results(self) -> None:
        """Each ended goal's one result, after the status that shows the end (a follower
        reads the run's last feedback before its result)."""
        for result in self._results:
            self.ctx.publish(self._result_key, result)
        self._results.clear()
