"""The DynaBARN-style generator (benchmarks/dynabarn.py): seeded, the three bands' counts and
speeds, movers clear of the start and inside the arena, a valid jde-eval scenario file."""

from __future__ import annotations

import math

from benchmarks.dynabarn import BANDS, GOAL, MOVER_RADIUS, START, START_KEEP_OUT, WALL, write
from simulator.scenario import load_scenarios


def test_bands_are_seeded_and_follow_their_ranges(tmp_path):
    first = load_scenarios(write(tmp_path / "a", seed=3, per_band=4, radius=0.22))
    again = load_scenarios(write(tmp_path / "b", seed=3, per_band=4, radius=0.22))
    other = load_scenarios(write(tmp_path / "c", seed=4, per_band=4, radius=0.22))
    assert [s.obstacles for s in first.scenarios] == [s.obstacles for s in again.scenarios]
    assert [s.obstacles for s in first.scenarios] != [s.obstacles for s in other.scenarios]
    assert first.robot_radius == 0.22 and len(first.scenarios) == 12
    for scenario in first.scenarios:
        fewest, most, slowest, fastest = BANDS[scenario.band]
        assert fewest <= len(scenario.obstacles) <= most
        assert math.dist(scenario.start[:2], scenario.goal) == math.dist(START[:2], GOAL)
        for mover in scenario.obstacles:
            assert slowest <= mover.speed <= fastest and mover.loop
            assert mover.size == [MOVER_RADIUS]
            assert math.dist(mover.path[0], START[:2]) >= START_KEEP_OUT
            assert all(WALL + MOVER_RADIUS < x < 26.0 - WALL - MOVER_RADIUS and
                       WALL + MOVER_RADIUS < y < 14.0 - WALL - MOVER_RADIUS
                       for x, y in mover.path)
