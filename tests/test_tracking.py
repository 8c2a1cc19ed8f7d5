"""What the Obstacles schema builds on: the evidence grid (cells seen free, cells hit) and the
tracker (clusters, centres, velocities, movers)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navigation.evidence import EvidenceGrid
from navigation.tracking import Tracker, TrackerParams, clusters, fit_centre

RES = 0.05


def arc(centre: tuple[float, float], radius: float, viewpoint: tuple[float, float],
        n: int = 9) -> np.ndarray:
    """The side of a circle facing ``viewpoint`` (points in beam order)."""
    towards = math.atan2(viewpoint[1] - centre[1], viewpoint[0] - centre[0])
    angles = towards + np.linspace(-1.0, 1.0, n)
    return np.column_stack((centre[0] + radius * np.cos(angles),
                            centre[1] + radius * np.sin(angles)))


def test_a_seen_arc_gives_the_circle_centre():
    for viewpoint in ((0.0, 0.0), (3.0, -2.0), (5.0, 1.5)):
        points = arc((3.0, 0.5), 0.3, viewpoint)
        [found] = clusters(points, viewpoint, TrackerParams())
        assert math.hypot(found.x - 3.0, found.y - 0.5) < 0.05, viewpoint
    guess = np.array([3.0, 0.3])
    assert np.hypot(*(fit_centre(arc((3.0, 0.5), 0.3, (0.0, 0.0)), guess, 0.3)
                      - [3.0, 0.5])) < 0.01


def test_clusters_split_at_gaps_and_drop_walls_and_specks():
    params = TrackerParams()
    two = np.vstack((arc((2.0, 1.0), 0.3, (0.0, 0.0)), arc((2.0, -1.0), 0.3, (0.0, 0.0))))
    assert len(clusters(two, (0.0, 0.0), params)) == 2
    wall = np.column_stack((np.full(40, 3.0), np.linspace(-1.0, 1.0, 40)))  # 2 m long
    assert clusters(wall, (0.0, 0.0), params) == []
    assert clusters(np.array([[1.0, 1.0]]), (0.0, 0.0), params) == []  # one echo


def test_a_walking_person_gets_its_velocity_and_is_a_mover():
    params = TrackerParams(window_s=0.8)
    tracker = Tracker(params)
    for k in range(15):
        t = 0.1 * k
        centre = (4.0 - 0.8 * t, 0.2 + 0.3 * t)  # 0.85 m/s towards the robot and left
        found = clusters(arc(centre, 0.3, (0.0, 0.0)), (0.0, 0.0), params,
                         fresh=np.ones(9, bool))  # it walks into cells seen free
        tracks = tracker.update(t, found)
    [track] = tracks
    assert (track.vx, track.vy) == pytest.approx((-0.8, 0.3), abs=0.05)
    assert track.moving(params)
    x, y = track.position(1.4 + 1.0)  # predicted one second on
    assert (x, y) == pytest.approx((4.0 - 0.8 * 2.4, 0.2 + 0.3 * 2.4), abs=0.1)
    # Out of sight it coasts for coast_s, then it is forgotten.
    assert len(tracker.update(1.4 + 0.5 * params.coast_s, [])) == 1
    assert tracker.update(1.4 + 1.5 * params.coast_s, []) == []


def test_without_evidence_of_free_space_a_wobbling_track_is_no_mover():
    params = TrackerParams()
    tracker = Tracker(params)
    for k in range(15):  # the centre estimate drifts 0.5 m/s, but never into free space
        found = clusters(arc((3.0 + 0.05 * k, 0.0), 0.3, (0.0, 0.0)), (0.0, 0.0), params)
        [track] = tracker.update(0.1 * k, found)
    assert track.speed > params.moving_speed and not track.moving(params)


def test_evidence_marks_free_cells_hits_and_clears_them():
    grid = EvidenceGrid((60, 60), RES, (0.0, 0.0))
    angles = np.array([-0.2, 0.0, 0.2])
    ranges = np.array([8.0, 1.5, 8.0])  # an echo 1.5 m ahead, nothing either side
    for k in range(6):
        grid.update(0.1 * k, (0.5, 1.5, 0.0), ranges, angles[0], 0.2, 8.0,
                    np.array([False, True, False]))
    hit = np.array([[2.0, 1.5]])
    assert grid.persistent(0.5, 0.4, 5)[30, 40]  # the echo's cell: hit 6 scans over 0.5 s
    assert not grid.persistent(0.5, 1.0, 5).any()  # not for long enough
    assert grid.seen_free(np.array([[1.0, 1.5]]), 0.4)[0]  # on the beam: seen free
    assert not grid.seen_free(hit, -1.0)[0]  # the hit cell itself never
    # The thing goes: a beam crosses its cell, which is free again.
    grid.update(0.6, (0.5, 1.5, 0.0), np.array([8.0, 2.5, 8.0]), -0.2, 0.2, 8.0,
                np.array([False, False, False]))
    assert not grid.persistent(0.6, 0.0, 1).any()
    assert grid.seen_free(hit, 0.6)[0]
