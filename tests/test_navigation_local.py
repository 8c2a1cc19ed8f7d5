"""The navigation behaviour in the in-process loop on the office map: every benchmark
scenario (benchmarks/behaviour_scenarios.yaml: close, medium, remote, winding, narrow, a bin
on the route, a walker crossing it) is reached without any contact, mostly under
Follow-Gradient, and with a command delay like the transport's. Fast and deterministic; the
multi-process stack is tests/test_navigation_stack.py."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from harness.local import LocalRuntime
from harness.local_stack import navigate
from navigation.run_metrics import run_figures
from simulator.scenario import load_scenarios
from simulator.sim_messages import MoverSpec

SCENARIOS = load_scenarios(Path(__file__).resolve().parents[1] / "benchmarks"
                           / "behaviour_scenarios.yaml")
NARROW = (6.5, 19.475), (9.5, 19.475)  # N1 → N2 through the 0.95 m passage


@pytest.fixture(scope="module")
def runtimes(tmp_path_factory):
    traces = tmp_path_factory.mktemp("traces")
    return {delay: LocalRuntime.registered(traces=traces, command_delay_s=delay)
            for delay in (0.0, 0.03)}


@pytest.mark.parametrize("delay", [0.0, 0.03])
@pytest.mark.parametrize("name", [s.name for s in SCENARIOS.scenarios])
def test_scenario_reached_without_contact(runtimes, name, delay):
    scenario = SCENARIOS.get(name)
    run = navigate(runtimes[delay], scenario.map_path, scenario.start, scenario.goal,
                   scenario.timeout_s, scenario.obstacles)
    assert (run.status.phase, run.status.reason) == ("arrived", ""), run.status
    route = run.trace.gradient.route_array()
    figures = run_figures(np.array([p.stamp for p in run.poses]), run.xy,
                          np.array([p.v for p in run.poses]), run.owners, route)
    assert figures.follow_share > 0.3, figures
    assert 0.9 < figures.path_ratio < 1.3, figures
    assert not run.collisions and run.min_clearance() > 0.0, run.collisions


def test_narrow_passage_n1_to_n2(runtimes):
    (start, goal) = NARROW
    run = navigate(runtimes[0.0], "office", (*start, 0.0), goal, 60.0)
    assert (run.status.phase, run.status.reason) == ("arrived", ""), run.status
    assert not run.collisions and run.min_clearance() > 0.0
    assert max(p.x for p in run.poses) < goal[0] + 0.6  # straight through, not round
    assert math.hypot(run.poses[-1].x - goal[0], run.poses[-1].y - goal[1]) < 0.6


@pytest.mark.parametrize("delay", [0.0, 0.03, 0.06])
def test_an_unexpected_bin_is_passed_with_a_real_margin(tmp_path, delay):
    """The bin of tests/test_navigation_stack.py across the route: VFF detours as soon as it
    blocks the way and keeps the body at least 0.12 m off it, up to twice the transport's
    command delay."""
    runtime = LocalRuntime.registered(traces=tmp_path, command_delay_s=delay)
    bin_xy, radius = (7.0, 12.1), 0.3
    run = navigate(runtime, "office", (2.0, 12.25, 0.0), (14.0, 12.25), 90.0,
                   [MoverSpec(name="bin", shape="circle", size=[radius], path=[list(bin_xy)],
                              speed=0.0)])
    assert (run.status.phase, run.status.reason) == ("arrived", ""), run.status
    gap = np.hypot(*(run.xy - bin_xy).T) - radius - 0.25
    assert gap.min() > 0.12, gap.min()
    assert "vff" in np.array(run.owners)[gap < 1.0]
