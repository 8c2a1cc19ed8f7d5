"""VFF's per-scan work runs as compiled loops (navigation.virtual_force_field, echo_memory,
echo_filter): each
one gives what the plain numpy expression of its definition gives, on random scans, points,
poses and memories (hypothesis)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from jde_runtime.config.params import node_params
from navigation.echo_filter import unexplained
from navigation.echo_memory import EchoMemory
from navigation.virtual_force_field import (
    GUARD_SAMPLES,
    GUARD_SCALES,
    SecurityArea,
    SpeedGuard,
    clearance_ahead,
    guarded_speed,
    in_security_area,
    laser_points,
    path_blocked,
    vff_resultant,
)
from schemas.body import vff_params

PARAMS = vff_params(node_params("vff"))
coordinate = st.floats(-4.0, 4.0, allow_nan=False)
points_st = hnp.arrays(np.float64, st.tuples(st.integers(0, 40), st.just(2)), elements=coordinate)
pose_st = st.tuples(coordinate, coordinate, st.floats(-math.pi, math.pi))
ranges_st = hnp.arrays(np.float32, st.integers(1, 60), elements=st.one_of(
    st.floats(-1.0, 12.0, width=32), st.sampled_from([np.nan, np.inf, -np.inf, 0.0, 8.0])))


def numpy_points(ranges, angle_min, increment, range_max):
    ranges = np.asarray(ranges, np.float64)
    echo = (ranges > 0.0) & (ranges < range_max)
    angles = angle_min + increment * np.arange(ranges.size)
    return ranges[echo, None] * np.column_stack((np.cos(angles), np.sin(angles)))[echo]


@settings(max_examples=200, deadline=None)
@given(ranges_st, st.floats(-math.pi, 0.0), st.floats(1e-3, 0.1))
def test_laser_points_are_the_echoes_in_range(ranges, angle_min, increment):
    assert np.allclose(laser_points(ranges, angle_min, increment, 8.0),
                       numpy_points(ranges, angle_min, increment, 8.0), rtol=0, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(points_st, st.floats(-math.pi, math.pi), st.floats(0.0, 2.0), st.floats(0.0, 3.0))
def test_point_tests_match_their_definitions(points, heading, half_width, reach):
    x, y = points[:, 0], points[:, 1]
    area = SecurityArea(front=reach, back=0.5 * reach, half_width=half_width)
    inside = (x <= area.front) & (x >= -area.back) & (np.abs(y) <= area.half_width)
    assert in_security_area(points, area) == bool(inside.any())
    c, s = math.cos(heading), math.sin(heading)
    along, across = x * c + y * s, y * c - x * s
    on_way = (along > 0.0) & (along <= reach) & (np.abs(across) <= half_width)
    assert path_blocked(points, heading, half_width, reach) == bool(on_way.any())
    ahead = (x > 0) & (np.abs(y) <= half_width)
    expected = float(np.hypot(x[ahead], y[ahead]).min()) if ahead.any() else math.inf
    assert clearance_ahead(points, half_width) == expected


@settings(max_examples=200, deadline=None)
@given(points_st, st.floats(-math.pi, math.pi))
def test_the_resultant_is_the_attraction_plus_each_points_inverse_square_push(points, heading):
    d = np.hypot(points[:, 0], points[:, 1])
    near = (d < PARAMS.window) & (d > 1e-6)
    gain = PARAMS.repulsion_gain * math.degrees(0.02)
    weights = np.linspace(0.5, 1.5, len(points))
    pushes = np.zeros_like(points)
    pushes[near] = -gain * weights[near, None] * points[near] / d[near, None] ** 3
    expected = pushes.sum(axis=0) + (math.cos(heading), math.sin(heading))
    found = vff_resultant(points, heading, 0.02, PARAMS, weights)
    assert np.allclose(found, expected, rtol=1e-12, atol=1e-12)


def numpy_guarded_speed(points, v, w, guard):
    now = np.hypot(points[:, 0], points[:, 1])
    keep = min(guard.radius + guard.margin, float(now.min())) - 1e-3
    for scale in GUARD_SCALES:
        u = v * scale
        travel = u * guard.reaction_s + u * u / (2.0 * guard.decel)
        near = points[now < keep + travel + 1e-3]
        if not len(near):
            return u
        d = np.linspace(travel / GUARD_SAMPLES, travel, GUARD_SAMPLES)
        curvature = w / u
        if abs(curvature) < 1e-6:
            xs, ys = d, np.zeros_like(d)
        else:
            xs = np.sin(curvature * d) / curvature
            ys = (1.0 - np.cos(curvature * d)) / curvature
        if np.hypot(near[:, None, 0] - xs, near[:, None, 1] - ys).min() >= keep:
            return u
    return 0.0


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.float64, st.tuples(st.integers(1, 30), st.just(2)),
                  elements=st.floats(-1.5, 1.5)),
       st.floats(0.01, 1.8), st.floats(-1.5, 1.5))
def test_guarded_speed_is_the_fastest_safe_stopping_arc(points, v, w):
    guard = PARAMS.guard
    got, expected = guarded_speed(points, v, w, guard), numpy_guarded_speed(points, v, w, guard)
    if got != expected:  # only a pose sampled a hair apart may decide differently
        tight = SpeedGuard(guard.radius, guard.margin - 1e-9, guard.decel, guard.reaction_s)
        loose = SpeedGuard(guard.radius, guard.margin + 1e-9, guard.decel, guard.reaction_s)
        assert numpy_guarded_speed(points, v, w, tight) != numpy_guarded_speed(points, v, w,
                                                                                loose)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 2.0), pose_st, points_st), min_size=1, max_size=6),
       pose_st)
def test_echo_memory_keeps_each_cells_latest_echo_out_of_view(sightings, pose):
    memory = EchoMemory(duration=0.8, cell=0.25)
    rows: dict[tuple[int, int], tuple[float, np.ndarray]] = {}
    for stamp, (x, y, theta), points in sightings:
        memory.add(stamp, (x, y, theta), points, within=3.0)
        rows = {cell: seen for cell, seen in rows.items() if 0.0 <= stamp - seen[0] <= 0.8}
        c, s = math.cos(theta), math.sin(theta)
        for px, py in points:  # the last echo of a cell in a scan is its latest
            if math.hypot(px, py) < 3.0:
                world = np.array([x + c * px - s * py, y + s * px + c * py])
                rows[tuple(np.floor(world / 0.25).astype(int))] = (stamp, world)
    local, weights = memory.out_of_view(pose, -math.pi / 2, math.pi / 2, 0.02)
    x, y, theta = pose
    c, s = math.cos(theta), math.sin(theta)
    hidden = []
    for _, (wx, wy) in (rows[cell] for cell in sorted(rows)):  # the memory's order
        lx, ly = c * (wx - x) + s * (wy - y), -s * (wx - x) + c * (wy - y)
        if abs(math.atan2(ly, lx)) > math.pi / 2 + 0.01:
            hidden.append((lx, ly))
    expected = np.array(hidden).reshape(-1, 2)
    assert local.shape == expected.shape
    keys = [tuple(p) for p in np.round(local, 9)]
    assert sorted(keys) == sorted(tuple(p) for p in np.round(expected, 9))
    distance = np.maximum(np.hypot(local[:, 0], local[:, 1]), 0.25)
    assert np.allclose(weights, np.maximum(0.25 / (distance * 0.02), 1.0))


@settings(max_examples=200, deadline=None)
@given(points_st, pose_st, st.booleans())
def test_unexplained_echoes_are_those_on_finite_cells(points, pose, read_only):
    field = np.where(np.arange(120).reshape(10, 12) % 3 == 0, np.inf, 1.0).astype(np.float32)
    field.flags.writeable = not read_only  # as a message's buffer gives it
    x, y, theta = pose
    c, s = math.cos(theta), math.sin(theta)
    world_x = x + c * points[:, 0] - s * points[:, 1]
    world_y = y + s * points[:, 0] + c * points[:, 1]
    cols = np.floor((world_x + 1.0) / 0.5).astype(int)
    rows = np.floor((world_y + 2.0) / 0.5).astype(int)
    inside = (rows >= 0) & (rows < 10) & (cols >= 0) & (cols < 12)
    expected = np.zeros(len(points), bool)
    expected[inside] = np.isfinite(field[rows[inside], cols[inside]])
    assert (unexplained(points, pose, field, 0.5, (-1.0, -2.0)) == expected).all()
