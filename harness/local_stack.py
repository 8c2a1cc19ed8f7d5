"""The navigation stack in one process (:class:`harness.local.LocalRuntime`) and an
operator-side helper mirroring :mod:`harness.stack`: reset, send a goal, run to the outcome,
and keep what an observer would have recorded (poses, clearances from the laser, collisions).

    runtime = LocalRuntime.registered(overrides={"follow-gradient": ["vicinity=3"]})
    run = navigate(runtime, "office", (2.0, 12.25, 0.0), (10.0, 12.25), timeout_s=60.0)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from harness.local import LocalRuntime
from navigation.footprint import Footprint
from operator_tools.goal_follower import GoalTracker, new_goal
from robot_interface.messages import Collision, LaserScan, Pose
from schemas.navigation_messages import GoalRequest, NavigationStatus, RunTrace
from simulator.engine import reset_request
from simulator.sim_messages import MoverSpec

SETTLE_S = 4.0  # s sim time: at most this long after the outcome for the trace
TRACE_POLL_S = 0.2  # s sim time between two trace queries


@dataclass
class LocalRun:
    status: NavigationStatus
    poses: list[Pose]
    clearances: list[tuple[float, float]]  # (stamp s, m from the body's edge to an echo)
    collisions: list[Collision]
    trace: RunTrace | None
    goal_id: int

    @property
    def xy(self) -> np.ndarray:
        return np.array([(p.x, p.y) for p in self.poses]).reshape(-1, 2)

    @property
    def owners(self) -> list[str]:
        return [p.controller for p in self.poses]

    def min_clearance(self) -> float:
        """m between the robot's edge and the nearest laser echo over the run."""
        return min((d for _, d in self.clearances), default=math.inf)


def navigate(runtime: LocalRuntime, map_name: str, start: tuple[float, float, float],
             goal: tuple[float, float], timeout_s: float,
             movers: Sequence[MoverSpec] = (), known_map: str = "") -> LocalRun:
    """Reset the simulation, send ``goal`` to Navigation (woken as by jde-ctl) and run until
    its outcome (at most ``timeout_s`` + 5 s of sim time), then let the robot settle.
    ``known_map``: the planner's map when it is not the world's."""
    runtime.reset(reset_request(map_name, start, list(movers), known_map=known_map))
    keys = runtime.keys
    poses = runtime.record(keys.pose)
    collisions = runtime.record(keys.collision)
    clearances: list[tuple[float, float]] = []
    body = runtime.sim.config.robot
    footprint = Footprint.of(body.radius, body.footprint)

    def on_scan(scan: LaserScan) -> None:
        clearances.append((scan.stamp, footprint.scan_clearance(
            scan.ranges_array(), scan.angle_min, scan.angle_increment, scan.range_max)))

    runtime.tap(keys.laser, on_scan)
    statuses = runtime.record(keys.schema_status("navigation"))
    sent = new_goal(*goal)
    tracker = GoalTracker(sent)
    goal_id = sent.goal_id
    runtime.tap(keys.schema_status("navigation"), tracker.on_status)
    runtime.tap(keys.schema_result("navigation"), tracker.on_result)
    runtime.deliver(keys.schema_goal("navigation"), GoalRequest(
        goal=sent.name, goal_id=goal_id, goal_x=sent.x, goal_y=sent.y))
    runtime.request("navigation", "wake", goal_x=sent.x, goal_y=sent.y,
                    goal_id=goal_id, goal_timeout_s=float(timeout_s))

    def outcome() -> NavigationStatus | None:
        ended = tracker.outcome
        return ended.status if ended is not None else None

    runtime.run_until(outcome, timeout_s + 5.0)
    status = outcome()
    if status is None:
        runtime.request("navigation", "sleep")
        status = next((s for s in reversed(statuses) if s.goal_id == goal_id),
                      NavigationStatus(goal_id=goal_id, phase="failed", reason="timeout"))
    trace: RunTrace | None = None
    for _ in range(round(SETTLE_S / TRACE_POLL_S)):
        trace = runtime.query(keys.schema_trace("navigation"), RunTrace)
        if trace is not None and trace.goal_id == goal_id:
            break
        trace = None
        runtime.run_until(lambda: False, TRACE_POLL_S)
    for key in (keys.pose, keys.collision, keys.laser, keys.schema_status("navigation"),
                keys.schema_result("navigation")):
        runtime.taps[key].clear()
    return LocalRun(status, poses, clearances, collisions, trace, goal_id)
