"""The full navigation stack as separate processes, and an operator-side client to drive it.

Used by the integration tests and the behaviour benchmark (and reusable by tools tests)::

    start_stack(processes, "office", rate=10.0, schema_params={"follow-gradient": ["vicinity=3"]})
    with StackClient(session, processes.robot) as stack:
        stack.wait_ready()
        stack.reset((4.0, 12.2, 0.0))
        goal_id = stack.send_goal(12.0, 18.0)
        status = stack.wait_outcome(goal_id, timeout=60.0)

``processes`` is a :class:`tests.conftest.Processes` (router endpoint and robot name in the
environment of every child). Timeouts are wall seconds; the schemas' own limits
(``goal_timeout_s`` …) are sim seconds.
"""

from __future__ import annotations

import itertools
import logging
import math
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import zenoh

from jde_runtime.protocol import (
    OPERATOR,
    ActivationRequest,
    Collision,
    Keys,
    LaserScan,
    MoverSpec,
    NavigationStatus,
    Pose,
    RunTrace,
    SimReply,
    SimReset,
    TreeReply,
)
from jde_runtime.wire import DropCounter, ParamValue, decode_or_drop
from tests.conftest import Processes

SCHEMAS = ("navigation", "build-gradient", "follow-gradient", "vff")
STARTUP_S = 60.0  # s wall: first starts compile / load numba caches on a loaded machine


class StackTimeout(TimeoutError):
    """A bounded wait of the stack client ran out."""


def wait_for(predicate: Callable[[], object], timeout: float, what: str,
             interval: float = 0.02) -> object:
    """Poll ``predicate`` until truthy; raise :class:`StackTimeout` after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise StackTimeout(f"timed out after {timeout:.1f} s waiting for {what}")
        time.sleep(interval)


def start_stack(processes: Processes, map_name: str = "office", rate: float = 10.0,
                extra_sim_args: Sequence[str] = (),
                schema_params: Mapping[str, Iterable[str]] | None = None,
                trace_dir: str | None = None) -> None:
    """Start jde-runtime (client of the test router), jde-sim on ``map_name`` at ``rate``
    and the four navigation schemas on the sim clock. ``schema_params``: schema name →
    ``key=value`` overrides; ``trace_dir``: Navigation's trace directory."""
    params = {name: list(values) for name, values in (schema_params or {}).items()}
    unknown = set(params) - set(SCHEMAS)
    if unknown:
        raise ValueError(f"schema_params for unknown schemas {sorted(unknown)}")
    if trace_dir is not None:
        params.setdefault("navigation", []).append(f"trace_dir={trace_dir}")
    processes.start("runtime", "jde_runtime.service", "--external-router")
    processes.start("sim", "simulator.service", "--map", map_name, "--rate", str(rate),
                    *extra_sim_args)
    for name in SCHEMAS:
        overrides = [arg for value in params.get(name, []) for arg in ("--param", value)]
        processes.start(name, "jde_runtime.cli", name, "--clock", "sim", *overrides)


@dataclass(frozen=True)
class Sample:
    wall: float  # time.monotonic() at reception
    message: object


class StackClient:
    """Operator side of one robot's stack: records poses, scans, collisions and navigation
    statuses, sends goals, resets the simulator and fetches traces."""

    def __init__(self, session: zenoh.Session, robot: str) -> None:
        self.session = session
        self.keys = Keys(robot)
        self._lock = threading.Lock()
        self._ids = itertools.count(1)
        self.poses: list[Pose] = []
        self.clearances: list[tuple[float, float]] = []  # (stamp s, nearest laser echo m)
        self.collisions: list[Collision] = []
        self.statuses: list[NavigationStatus] = []
        self._drops = DropCounter(logging.getLogger("tests.stack"))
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

    def _receiver(self, cls: type, into: list) -> Callable[[zenoh.Sample], None]:
        def receive(sample: zenoh.Sample) -> None:
            message = decode_or_drop(cls, sample.payload.to_bytes(), str(sample.key_expr),
                                     self._drops)
            if message is not None:
                with self._lock:
                    into.append(message)
        return receive

    def _on_scan(self, sample: zenoh.Sample) -> None:
        scan = decode_or_drop(LaserScan, sample.payload.to_bytes(), str(sample.key_expr),
                              self._drops)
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
        for reply in self.session.get(self.keys.runtime_tree, timeout=timeout):
            if reply.ok is not None:
                return TreeReply.decode(reply.ok.payload.to_bytes())
        return None

    def trace(self, goal_id: int, timeout: float = 10.0) -> RunTrace:
        """Navigation's RunTrace of ``goal_id`` (waits until it is served)."""
        def fetch() -> RunTrace | None:
            for reply in self.session.get(self.keys.schema_trace("navigation"), timeout=2.0):
                if reply.ok is not None:
                    trace = RunTrace.decode(reply.ok.payload.to_bytes())
                    if trace.goal_id == goal_id:
                        return trace
            return None
        return wait_for(fetch, timeout, f"the trace of goal {goal_id}", interval=0.2)

    # --- acting ----------------------------------------------------------------------------
    def wait_ready(self, timeout: float = STARTUP_S) -> None:
        """Until the runtime knows the four schemas alive and the simulator publishes."""
        def ready() -> bool:
            tree = self.tree()
            alive = {s.name for s in tree.schemas if s.alive} if tree else set()
            return set(SCHEMAS) <= alive and self.last_pose() is not None
        wait_for(ready, timeout, "the runtime, the simulator and the four schemas",
                 interval=0.2)

    def reset(self, pose: tuple[float, float, float], movers: Sequence[MoverSpec] = (),
              intruder: tuple[float, float, float] | None = None, map_name: str = "",
              timeout: float = 10.0) -> SimReply:
        """Reconfigure the simulator and wait until a pose of the new run arrives."""
        request = SimReset(map=map_name, pose=list(pose), movers=list(movers),
                           intruder=list(intruder) if intruder else [])
        replies = [r for r in self.session.get(self.keys.sim_control, payload=request.encode(),
                                               timeout=timeout) if r.ok is not None]
        if not replies:
            raise StackTimeout("the simulator did not answer the reset")
        reply = SimReply.decode(replies[0].ok.payload.to_bytes())
        if not reply.ok:
            raise ValueError(f"reset refused: {reply.error}")

        def placed() -> bool:
            last = self.last_pose()
            return last is not None and math.hypot(last.x - pose[0], last.y - pose[1]) < 0.05
        wait_for(placed, timeout, f"the robot at {pose[:2]}")
        time.sleep(0.2)  # the schemas hear the new pose too
        return reply

    def send_goal(self, x: float, y: float, goal_id: int | None = None,
                  **params: ParamValue) -> int:
        """Wake (or modulate) Navigation with a goal (and any other Navigation parameter,
        e.g. ``goal_timeout_s``); return its goal_id."""
        goal_id = next(self._ids) if goal_id is None else goal_id
        params.update(goal_x=float(x), goal_y=float(y), goal_id=int(goal_id))
        self.session.put(self.keys.runtime_request, ActivationRequest(
            requester=OPERATOR, target="navigation", action="wake", params=params).encode())
        return goal_id

    def cancel(self) -> None:
        self.session.put(self.keys.runtime_request, ActivationRequest(
            requester=OPERATOR, target="navigation", action="sleep").encode())

    def wait_outcome(self, goal_id: int, timeout: float) -> NavigationStatus:
        """The first arrived / failed status of ``goal_id``."""
        def outcome() -> NavigationStatus | None:
            status = self.status(goal_id)
            return status if status is not None and status.phase in ("arrived", "failed") \
                else None
        try:
            return wait_for(outcome, timeout, f"the outcome of goal {goal_id}", interval=0.1)
        except StackTimeout as error:
            raise StackTimeout(f"{error}; last status: {self.status(goal_id)}") from None
