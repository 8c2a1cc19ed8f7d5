"""BARN worlds (benchmarks/barn_worlds.py) on the shared data, when it is beside the checkout:
the reconstruction, the protocol's figures, and a few of the hardest worlds driven through in
the in-process loop at the Jackal's size. The whole benchmark is benchmarks/barn_bench.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.barn_bench import run_all, summary, write_scenarios
from benchmarks.barn_worlds import (
    GOAL_DISTANCE,
    JACKAL_RADIUS,
    START_OFFSET,
    data_file,
    load_worlds,
)
from simulator.scenario import load_scenarios

pytestmark = pytest.mark.skipif(not data_file().is_file(), reason="no BARN data beside the "
                                "checkout (../shared/benchmarks/barn)")
HARD = (60, 118, 220, 250)  # stuck or touching under earlier versions


@pytest.fixture(scope="module")
def worlds():
    return load_worlds()


def test_worlds_follow_the_protocol(worlds, tmp_path):
    assert len(worlds) == 300
    world = worlds[0]
    x, y, theta = world.start
    assert (x, theta) == pytest.approx((world.cell_xy(14.5, 0.0)[0] - START_OFFSET, 0.0))
    assert math.hypot(world.goal[0] - x, world.goal[1] - y) == pytest.approx(GOAL_DISTANCE)
    assert world.reference_length >= GOAL_DISTANCE - 1e-9
    assert world.optimal_time == pytest.approx(world.reference_length / 2.0)
    solid = world.solid(0.025)
    cylinders = world.cylinders()
    # Solid exactly within 0.075 m of a cylinder centre (the reconstruction's radius).
    for cx, cy in cylinders[:10]:
        assert solid[int(cy / 0.025), int(cx / 0.025)]
    path = write_scenarios(worlds[:2], tmp_path, JACKAL_RADIUS)
    scenarios = load_scenarios(path)
    assert scenarios.robot == {"radius": JACKAL_RADIUS}
    first = scenarios.scenarios[0]
    assert first.optimal_time_s == pytest.approx(world.optimal_time, abs=1e-3)
    assert (first.timeout_s, first.success_radius) == (100.0, 1.0)


def test_the_hard_worlds_are_driven_through(worlds, tmp_path):
    # As barn_bench.py runs them (no command delay; with 30 ms, world 118 still gets stuck).
    outcomes = run_all([worlds[i] for i in HARD], JACKAL_RADIUS, 0.0, tmp_path, verbose=False)
    figures = summary(outcomes)
    assert figures["success"] == 1.0, [(o.index, o.reason) for o in outcomes]
    assert figures["score"] > 0.3
    assert np.all([o.time_s < 4 * o.optimal_s for o in outcomes])


def test_no_map_scenarios_give_the_planner_the_arena_only(worlds, tmp_path):
    path = write_scenarios(worlds[:2], tmp_path, JACKAL_RADIUS, no_map=True)
    scenario = load_scenarios(path).scenarios[0]
    assert scenario.known_map_path.endswith("barn_000_arena.yaml")
    full, arena = worlds[0].solid(0.025), worlds[0].solid(0.025, arena_only=True)
    assert arena.sum() < full.sum() and not (arena & ~full).any()  # a part of the world
    assert arena[:6].any(axis=0).mean() > 0.95  # the side wall runs the whole way
    assert not arena[arena.shape[0] // 2].any()  # and nothing between the walls
