"""The full navigation stack as separate processes, and an operator-side client to drive it.

Used by the integration tests and the behaviour benchmark (and reusable by tools tests)::

    start_stack(processes, "office", rate=10.0, schema_params={"follow-gradient": ["vicinity=3"]})
    with StackClient(session, processes.robot) as stack:
        stack.wait_ready()
        stack.reset((4.0, 12.2, 0.0))
        goal_id = stack.send_goal(12.0, 18.0)
        status = stack.wait_outcome(goal_id, timeout=60.0)

``processes`` is a :class:`harness.processes.Processes` (router endpoint and robot name in the
environment of every child). Timeouts are wall seconds; the schemas' own limits
(``goal_timeout_s`` …) are sim seconds.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import zenoh

from bringup.composition import SCHEMAS, StackOptions, stack_specs
from harness.processes import Processes, poll
from jde_runtime.transport.dispatch import decode_sample
from jde_runtime.wire.codec import DropCounter, ParamValue
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import TreeReply
from operator_tools import client
from operator_tools.goal_follower import GoalFollower, GoalRun
from robot_interface.messages import Collision, LaserScan, Pose
from schemas.navigation_messages import (
    NAVIGATION_SCHEMA,
    NavigationPhase,
    NavigationStatus,
    RunTrace,
)
from simulator.sim_messages import MoverSpec, SimReply, SimReset

STARTUP_S = 60.0  # s wall: first starts compile / load numba caches on a loaded machine


class StackTimeout(TimeoutError):
    """A bounded wait of the stack client ran out."""


def wait_for(predicate: Callable[[], object], timeout: float, what: str,
             interval: float = 0.02) -> object:
    """Poll ``predicate`` until truthy; raise :class:`StackTimeout` after ``timeout`` s."""
    return poll(predicate, timeout, what, interval, StackTimeout)


def start_stack(processes: Processes, map_name: str = "office", rate: float = 10.0,
                extra_sim_args: Sequence[str] = (),
                schema_params: Mapping[str, Iterable[str]] | None = None,
                trace_dir: str | None = None, lockstep: bool = False,
                params: str | None = None) -> None:
    """Start the stack of ``jde up`` (:func:`bringup.composition.stack_specs`): the runtime (a
    client of the test router), jde-sim on ``map_name`` at ``rate`` and every registered
    schema on the sim clock. ``schema_params``: schema name → ``key=value`` overrides;
    ``trace_dir``: Navigation's trace directory; ``lockstep``: runtime and simulator in
    lockstep; ``params``: a parameter file for every process."""
    overrides = {name: list(values) for name, values in (schema_params or {}).items()}
    unknown = set(overrides) - set(SCHEMAS)
    if unknown:
        raise ValueError(f"schema_params for unknown schemas {sorted(unknown)}")
    if trace_dir is not None:
        overrides.setdefault(NAVIGATION_SCHEMA, []).append(f"trace_dir={trace_dir}")
    options = StackOptions(router=processes.endpoint, robot=processes.robot,
                           external_router=True, map=map_name, rate=rate,
                           schema_params=overrides, lockstep=lockstep, params=params)
    for spec in stack_specs(options):
        extra = tuple(extra_sim_args) if spec.name == "sim" else ()
        processes.start(spec.name, spec.module, *spec.args, *extra)


@dataclass(frozen=True)
class Sample:
    wall: float  # time.monotonic() at reception
    message: object


class StackClient:
    """Operator side of one robot's stack: records poses, scans, collisions and navigation
    statuses, sends goals, resets the simulator and fetches traces. ``role``: the session's
    role in a secure stack (the tree is asked on its own lane), None on the plain stack."""

    def __init__(self, session: zenoh.Session, robot: str, role: str | None = None) -> None:
        self.session = session
        self.keys = Keys(robot, role)
        self._lock = threading.Lock()
        self.goals = GoalFollower(session, self.keys)
        self._runs: dict[int, GoalRun] = {}  # goal_id → the goal sent with it
        self.poses: list[Pose] = []
        self.clearances: list[tuple[float, float]] = []  # (stamp s, nearest laser echo m)
        self.collisions: list[Collision] = []
        self.statuses: list[NavigationStatus] = []
        self._drops = DropCounter(logging.getLogger("harness.stack"))
        keys = self.keys
        self._subscribers = [
            session.declare_subscriber(keys.pose, self._receiver(Pose, self.poses)),
            session.declare_subscriber(keys.collision,
                                       self._receiver(Collision, self.collisions)),
            session.declare_subscriber(keys.schema_status("navigation"),
                                       self._receiver(NavigationStatus, self.statuses)),
            session.declare_subscriber(keys.laser, self._on_scan),
        ]

    def __enter__(self) -> StackClient:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def close(self) -> None:
        for subscriber in self._subscribers:
            subscriber.undeclare()
        self._subscribers.clear()
        self.goals.close()

    def _receiver(self, cls: type, into: list) -> Callable[[zenoh.Sample], None]:
        def receive(sample: zenoh.Sample) -> None:
            message = decode_sample(cls, sample, self._drops)
            if message is not None:
                with self._lock:
                    into.append(message)
        return receive

    def _on_scan(self, sample: zenoh.Sample) -> None:
        scan = decode_sample(LaserScan, sample, self._drops)
        if scan is None:
            return
        ranges = scan.ranges_array()
        echoes = ranges[ranges < scan.range_max]
        nearest = float(echoes.min()) if echoes.size else math.inf
        with self._lock:
            self.clearances.append((scan.stamp, nearest))

    # --- reading ---------------------------------------------------------------------------
    def mark(self) -> dict[str, int]:
        """Positions in every record, to read what came after with :meth:`since`."""
        with self._lock:
            return {name: len(getattr(self, name))
                    for name in ("poses", "clearances", "collisions", "statuses")}

    def since(self, mark: Mapping[str, int], name: str) -> list:
        with self._lock:
            return list(getattr(self, name)[mark.get(name, 0):])

    def last_pose(self) -> Pose | None:
        with self._lock:
            return self.poses[-1] if self.poses else None

    def status(self, goal_id: int) -> NavigationStatus | None:
        """The latest status published for ``goal_id``."""
        with self._lock:
            for status in reversed(self.statuses):
                if status.goal_id == goal_id:
                    return status
        return None

    def tree(self, timeout: float = 2.0) -> TreeReply | None:
        return client.query_one(self.session, self.keys.tree, TreeReply, timeout=timeout)

    def trace(self, goal_id: int, timeout: float = 10.0) -> RunTrace:
        """Navigation's RunTrace of ``goal_id`` (waits until it is served)."""
        trace = client.wait_trace(self.session, self.keys, goal_id, timeout)
        if trace is None:
            raise StackTimeout(f"timed out after {timeout:.1f} s waiting for the trace of "
                               f"goal {goal_id}")
        return trace

    # --- acting ----------------------------------------------------------------------------
    def wait_ready(self, timeout: float = STARTUP_S) -> None:
        """Until the runtime knows every registered schema alive and the simulator publishes."""
        def ready() -> bool:
            tree = self.tree()
            alive = {s.name for s in tree.schemas if s.alive} if tree else set()
            return set(SCHEMAS) <= alive and self.last_pose() is not None
        wait_for(ready, timeout, "the runtime, the simulator and every registered schema",
                 interval=0.2)

    def reset(self, pose: tuple[float, float, float], movers: Sequence[MoverSpec] = (),
              intruder: tuple[float, float, float] | None = None, map_name: str = "",
              timeout: float = 10.0) -> SimReply:
        """Reconfigure the simulator and wait until a pose of the new run arrives."""
        request = SimReset(map=map_name, pose=list(pose), movers=list(movers),
                           intruder=list(intruder) if intruder else [])
        try:
            reply = client.reset_sim(self.session, self.keys, request, timeout=timeout)
        except client.StackError as error:
            raise StackTimeout(str(error)) from None
        if not reply.ok:
            raise ValueError(f"reset refused: {reply.error}")

        def placed() -> bool:
            last = self.last_pose()
            return last is not None and math.hypot(last.x - pose[0], last.y - pose[1]) < 0.05
        wait_for(placed, timeout, f"the robot at {pose[:2]}")
        time.sleep(0.2)  # the schemas hear the new pose too
        return reply

    def send_goal(self, x: float, y: float, **params: ParamValue) -> int:
        """Send a new goal through the goal protocol (with any other Navigation parameter,
        e.g. ``goal_timeout_s``); return its goal_id (its run is ``runs[goal_id]``)."""
        run = self.goals.send(x, y, **params)
        self._runs[run.goal_id] = run
        return run.goal_id

    def run(self, goal_id: int) -> GoalRun:
        """The follower of a goal sent with :meth:`send_goal`."""
        return self._runs[goal_id]

    def cancel(self) -> None:
        client.cancel(self.session, self.keys)

    def wait_outcome(self, goal_id: int, timeout: float) -> NavigationStatus:
        """The status that ended goal ``goal_id`` (arrived or failed), as its follower saw
        it end."""
        outcome = self.run(goal_id).wait(timeout)
        if outcome is None or outcome.status is None:
            raise StackTimeout(f"timed out after {timeout:.1f} s waiting for the outcome of "
                               f"goal {goal_id} ({outcome}); last status: "
                               f"{self.status(goal_id)}")
        if NavigationPhase(outcome.status.phase).done:
            return outcome.status
        # The result ended it before a status showed the end: it came first (status and
        # result travel on two keys), or Navigation's status moved on to a newer goal.
        phase = NavigationPhase.ARRIVED if outcome.arrived else NavigationPhase.FAILED
        return dataclasses.replace(outcome.status, phase=phase.value, reason=outcome.reason,
                                   message=outcome.message)
