"""The goal protocol's operator side, like a ROS 2 action client: send a goal named by a uuid4,
learn that it is accepted (or rejected, with the reason), receive its feedback (distance
left, speed, the schema driving) and its one result (arrived, failed with the reason,
rejected, cancelled, or preempted by a newer goal). jde-ctl, ``jde up --goal``, jde-eval, the
harness, the viewer and the ROS 2 bridge all follow goals through it.

On the wire (keys of ``jde_runtime.wire.keys.Keys``): the operator puts a ``GoalRequest`` on
``schema/navigation/goal`` and then wakes Navigation with the goal (goal_x, goal_y and
goal_id, the uuid's tag: the JDE modulation); Navigation's ``NavigationStatus`` on
``schema/navigation/status`` is the feedback (with ``accepted``), its ``GoalResult`` on
``schema/navigation/result`` the result. :class:`GoalTracker` is the protocol's rule, free of
any transport (the in-process loop feeds it too); :class:`GoalFollower` puts it on Zenoh.
"""

from __future__ import annotations

import queue
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass

import zenoh

from jde_runtime.wire.codec import ParamValue
from jde_runtime.wire.keys import Keys
from operator_tools import client
from schemas.navigation_messages import (
    NAVIGATION_SCHEMA,
    FailureReason,
    GoalRequest,
    GoalResult,
    NavigationPhase,
    NavigationStatus,
    RunResult,
    goal_tag,
    run_result,
)

ACCEPT_WAIT_S = 5.0  # s, wall: a goal Navigation reports nothing of within this is rejected


def new_goal_id() -> str:
    """A goal's name, unique across processes and machines: a uuid4 in 32 hex digits."""
    return uuid.uuid4().hex


@dataclass(frozen=True)
class Goal:
    """One goal: its uuid and destination (m, world)."""

    name: str
    x: float
    y: float

    @property
    def goal_id(self) -> int:
        """The tag the wake's modulation carries (goal_id)."""
        return goal_tag(self.name)

    def owns(self, goal_id: int, name: str) -> bool:
        """A message of this goal: its tag, and its uuid unless Navigation never heard it."""
        return goal_id == self.goal_id and name in ("", self.name)


@dataclass(frozen=True)
class Accepted:
    """The goal passed Navigation's checks: it is being run."""

    status: NavigationStatus


@dataclass(frozen=True)
class Feedback:
    """A status of the goal: its phase, distance left, speed, the schema driving."""

    status: NavigationStatus


@dataclass(frozen=True)
class Outcome:
    """The goal's one result."""

    result: RunResult
    reason: str = FailureReason.NONE
    message: str = ""
    elapsed_s: float = 0.0  # s sim time on the goal
    status: NavigationStatus | None = None  # the goal's latest status, if any came

    @property
    def arrived(self) -> bool:
        return self.result is RunResult.ARRIVED


GoalEvent = Accepted | Feedback | Outcome


class GoalTracker:
    """What Navigation's messages say of one goal, event by event (transport-free)."""

    def __init__(self, goal: Goal) -> None:
        self.goal = goal
        self.accepted = False
        self.status: NavigationStatus | None = None  # the goal's latest status
        self.outcome: Outcome | None = None

    def on_status(self, status: NavigationStatus) -> list[GoalEvent]:
        if self.outcome is not None:
            return []
        if not self.goal.owns(status.goal_id, status.goal):
            if self.status is not None and status.goal_id not in (0, self.goal.goal_id):
                # Navigation runs another goal now: ours was replaced (its result is lost).
                return self._end(Outcome(RunResult.PREEMPTED, FailureReason.PREEMPTED,
                                         f"Navigation runs goal {status.goal or status.goal_id}",
                                         self.status.elapsed_s, self.status))
            return []
        self.status = status
        events: list[GoalEvent] = []
        if status.accepted and not self.accepted:
            self.accepted = True
            events.append(Accepted(status))
        events.append(Feedback(status))
        phase = NavigationPhase(status.phase)
        if phase.done:  # the result's backstop: a status that ended the run ends the goal
            events += self._end(Outcome(run_result(phase, status.reason), status.reason,
                                        status.message, status.elapsed_s, status))
        return events

    def on_result(self, result: GoalResult) -> list[GoalEvent]:
        if self.outcome is not None or not self.goal.owns(result.goal_id, result.goal):
            return []
        return self._end(Outcome(RunResult(result.result), result.reason, result.message,
                                 result.elapsed_s, self.status))

    def reject(self, reason: str) -> list[GoalEvent]:
        """The goal never reached Navigation (or it never answered)."""
        if self.outcome is not None:
            return []
        return self._end(Outcome(RunResult.REJECTED, FailureReason.NONE, reason))

    def _end(self, outcome: Outcome) -> list[GoalEvent]:
        self.outcome = outcome
        return [outcome]


class GoalRun:
    """One goal sent through a :class:`GoalFollower`: its events, in order."""

    def __init__(self, goal: Goal, accept_wait_s: float = ACCEPT_WAIT_S) -> None:
        self.goal = goal
        self.accept_wait_s = accept_wait_s
        self.tracker = GoalTracker(goal)
        self.sent = time.monotonic()
        self._events: queue.Queue[GoalEvent] = queue.Queue()
        self._lock = threading.Lock()

    @property
    def goal_id(self) -> int:
        return self.goal.goal_id

    @property
    def status(self) -> NavigationStatus | None:
        return self.tracker.status

    @property
    def outcome(self) -> Outcome | None:
        return self.tracker.outcome

    def feed(self, events: list[GoalEvent]) -> None:
        for event in events:
            self._events.put(event)

    def next_event(self, wait_s: float) -> GoalEvent | None:
        """The next event within ``wait_s`` wall seconds, or None. A goal Navigation said
        nothing of within ``accept_wait_s`` of its sending ends rejected."""
        try:
            return self._events.get(timeout=max(0.0, wait_s))
        except queue.Empty:
            pass
        with self._lock:
            if self.tracker.status is None \
                    and time.monotonic() - self.sent >= self.accept_wait_s:
                self.feed(self.tracker.reject(
                    f"Navigation did not take the goal (no status for it within "
                    f"{self.accept_wait_s:g} s)"))
        try:
            return self._events.get_nowait()
        except queue.Empty:
            return None

    def wait(self, timeout: float, stop: threading.Event | None = None) -> Outcome | None:
        """The goal's result within ``timeout`` wall seconds, or None (also when ``stop``
        is set)."""
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0 and not (stop and stop.is_set()):
            event = self.next_event(min(left, 0.2))
            if isinstance(event, Outcome):
                return event
        return self.outcome


class GoalFollower:
    """Sends goals to Navigation and follows them over Zenoh (a context manager: its
    subscribers end with it). Every goal sent through it is followed; events of one goal
    come in the order the messages arrived."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self.session, self.keys = session, keys
        self._runs: list[GoalRun] = []
        self._lock = threading.Lock()
        self._subscribers = [
            client.subscribe_status(session, keys, self._on_status),
            client.subscribe(session, keys.schema_result(NAVIGATION_SCHEMA), GoalResult,
                             self._on_result)]

    def send(self, x: float, y: float, **params: ParamValue) -> GoalRun:
        """Send a new goal (and any other Navigation parameter, e.g. ``goal_timeout_s``)."""
        run = GoalRun(new_goal(x, y))
        with self._lock:
            self._runs.append(run)
        put_goal(self.session, self.keys, run.goal, **params)
        return run

    def _on_status(self, status: NavigationStatus) -> None:
        self._feed(lambda tracker: tracker.on_status(status))

    def _on_result(self, result: GoalResult) -> None:
        self._feed(lambda tracker: tracker.on_result(result))

    def _feed(self, events_of: Callable[[GoalTracker], list[GoalEvent]]) -> None:
        """Each followed run's events of one message; the runs that ended are let go."""
        with self._lock:
            for run in self._runs:
                with run._lock:
                    run.feed(events_of(run.tracker))
            self._runs = [run for run in self._runs if run.outcome is None]

    def close(self) -> None:
        for subscriber in self._subscribers:
            subscriber.undeclare()

    def __enter__(self) -> GoalFollower:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def new_goal(x: float, y: float) -> Goal:
    """A new goal to (x, y), m: a fresh uuid."""
    return Goal(new_goal_id(), float(x), float(y))


def put_goal(session: zenoh.Session, keys: Keys, goal: Goal, **params: ParamValue) -> None:
    """Name the goal to Navigation (its GoalRequest), then wake (or modulate) it with the
    destination, as the operator."""
    session.put(keys.schema_goal(NAVIGATION_SCHEMA), GoalRequest(
        goal=goal.name, goal_id=goal.goal_id, goal_x=goal.x, goal_y=goal.y).encode())
    client.wake_navigation(session, keys, goal.x, goal.y, goal.goal_id, **params)
