"""People and things that are not in the map, in the in-process loop: every scenario of the
moving-obstacle sets (scenarios/office_moving.yaml, scenarios/depot_moving.yaml when Nav2's
depot is beside the checkout) and the paper's obstacle runs is reached without a contact,
off the walls. Give-Way, Recovery and the replanning do their part; the multi-process stack
runs the same schemas (tests/test_navigation_stack.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from harness.local import LocalRuntime
from harness.local_stack import navigate
from maps import MapError, load_map
from navigation.gradient import clearance
from simulator.scenario import ScenarioError, load_scenarios

REPO = Path(__file__).resolve().parents[1]
WALL_MARGIN = 0.05  # m the body keeps off the map's walls (the benchmarks report it)



def cases() -> list:
    found = []
    for name, only in (("office_moving", None), ("depot_moving", None),
                       ("paper", ("office-obstacle-crossing", "office-obstacle-oncoming",
                                  "office-obstacle-blocking"))):
        try:
            scenarios = load_scenarios(REPO / "scenarios" / f"{name}.yaml")
        except (ScenarioError, MapError):
            continue  # the shared maps are not there
        for scenario in scenarios.scenarios:
            if only is None or scenario.name in only:
                found.append(pytest.param(scenario, scenarios.robot_radius, id=scenario.name))
    return found


@pytest.fixture(scope="module")
def runtime(tmp_path_factory):
    traces = tmp_path_factory.mktemp("traces")
    return LocalRuntime.registered(traces=traces, command_delay_s=0.03)


@pytest.mark.parametrize(("scenario", "radius"), cases())
def test_reached_without_contact(runtime, scenario, radius):
    run = navigate(runtime, scenario.map_path, scenario.start, scenario.goal,
                   scenario.timeout_s, scenario.obstacles)
    assert (run.status.phase, run.status.reason) == ("arrived", ""), run.status
    assert not run.collisions, [(c.stamp, c.other) for c in run.collisions]
    occupancy = load_map(scenario.map_path)
    distance = clearance(occupancy.solid, occupancy.resolution, border=True)
    cols = ((run.xy[:, 0] - occupancy.origin[0]) / occupancy.resolution).astype(int)
    rows = ((run.xy[:, 1] - occupancy.origin[1]) / occupancy.resolution).astype(int)
    assert distance[rows, cols].min() - radius > WALL_MARGIN
    assert np.hypot(*(run.xy[-1] - scenario.goal)) < scenario.success_radius
