"""Run figures used by the integration tests and the behaviour benchmark."""

from __future__ import annotations

import numpy as np
import pytest

from navigation.run_metrics import overshoot, route_deviation, run_figures

ROUTE = np.array([[0.0, 0.0], [10.0, 0.0]])


def test_deviation_is_the_distance_to_the_polyline():
    xy = np.array([[1.0, 0.3], [5.0, -0.2], [11.0, 0.0]])
    assert route_deviation(xy, ROUTE) == pytest.approx([0.3, 0.2, 1.0], abs=0.011)


def test_overshoot_past_the_goal():
    approach = np.column_stack((np.linspace(0, 9.7, 50), np.zeros(50)))
    stopped_short = approach
    assert overshoot(stopped_short, (10.0, 0.0), 0.4) == 0.0
    coasting = np.vstack((approach, [[10.2, 0.05], [10.5, 0.1]]))
    assert overshoot(coasting, (10.0, 0.0), 0.4) == pytest.approx(0.5, abs=0.01)
    assert overshoot(approach[:10], (10.0, 0.0), 0.4) == 0.0  # never got there


def test_figures_count_only_driving_samples():
    n = 11
    stamps = np.arange(n, dtype=float)
    xy = np.column_stack((np.arange(n, dtype=float), np.zeros(n)))
    speeds = np.full(n, 1.0)
    speeds[5] = 1.8
    owners = ["navigation"] + ["follow-gradient"] * 4 + ["vff"] * 2 + ["follow-gradient"] * 3 \
        + ["runtime"]
    figures = run_figures(stamps, xy, speeds, owners, ROUTE)
    assert figures.time_s == 8.0 and figures.path_m == 8.0
    assert figures.mean_speed == 1.0 and figures.peak_speed == 1.8
    assert figures.vff_share == pytest.approx(2 / 9)
    assert figures.handovers == 1
    assert figures.path_ratio == pytest.approx(0.8)
    assert figures.mean_deviation == pytest.approx(0.0, abs=1e-9)
