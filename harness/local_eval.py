"""jde-eval's records from the in-process loop: a scenario run by
:func:`harness.local_stack.navigate` and measured as :mod:`evaluation.evaluate` measures it
(:func:`evaluation.records.record`), for tuning sweeps over generated sets at a fraction
of the multi-process stack's cost. Lockstep both ways: the same set gives the same records
every time."""

from __future__ import annotations

import math
from typing import Any

from evaluation.records import record
from harness.local import LocalRuntime
from harness.local_stack import navigate
from navigation.run_metrics import RunMetrics
from simulator.scenario import Scenario


def evaluate_local(runtime: LocalRuntime, scenario: Scenario) -> dict[str, Any]:
    """The record of one scenario run in ``runtime`` (time from the goal to Navigation's
    outcome, or the timeout)."""
    run = navigate(runtime, scenario.map_path, scenario.start, scenario.goal,
                   scenario.timeout_s, scenario.obstacles, scenario.known_map_path)
    metrics = RunMetrics()
    for pose in run.poses:
        metrics.add_pose(pose.stamp, pose.x, pose.y, pose.v, pose.controller, pose.collisions,
                         pose.w)
    for _, nearest in run.clearances:
        if math.isfinite(nearest):
            metrics.add_clearance(nearest)
    status = run.status
    position = metrics.position
    arrived = status.phase == "arrived" and position is not None
    missed = arrived and math.dist(position, scenario.goal) > scenario.success_radius
    reason = "" if arrived and not missed else ("missed" if missed else
                                                status.reason or status.phase or "timeout")
    time_s = min(status.elapsed_s, scenario.timeout_s)
    return record(scenario, metrics, arrived and not missed, reason, time_s, status.route_m)
