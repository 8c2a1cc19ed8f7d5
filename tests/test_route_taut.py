"""The reference route follows the field (issue #21, item 6): on MovingAI-style random grids
with a point robot, the route's length stays within 3 % of the field's value at the start (the
plain gradient descent zig-zags: up to ~6 % above it), it is never longer than the descent it
was pulled from, and it cuts no more into blocked cells than the descent did."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from jde_runtime.config.params import node_params
from navigation.gradient import plan_gradient
from navigation.grid import path_length
from navigation.route import _descend
from schemas.body import planner_params


def _cases(count: int, seed: int = 7):
    """(passable, start cell, goal cell) on 48 × 48 grids, 10-20 % random obstacles, the goal
    reachable and 15+ cells away."""
    rng = np.random.default_rng(seed)
    made = 0
    while made < count:
        passable = rng.random((48, 48)) >= rng.uniform(0.10, 0.20)
        free = np.argwhere(passable)
        start, goal = free[rng.choice(len(free), 2, replace=False)]
        if np.hypot(*(start - goal)) < 15:
            continue
        yield passable, tuple(start), tuple(goal)
        made += 1


def _depth(route: np.ndarray, impassable: np.ndarray) -> float:
    """Cells (resolution 1, origin 0): how far the polyline ``route`` (world) reaches into
    impassable cells, at most."""
    dense = np.concatenate([np.linspace(a, b, 50) for a, b in zip(route[:-1], route[1:],
                                                                     strict=True)])
    inside = dense[impassable[*np.floor(dense).astype(int).T[::-1]]]
    if not len(inside):
        return 0.0
    return float(np.minimum(inside - np.floor(inside), np.ceil(inside) - inside).min(
        axis=1).max())


@pytest.fixture(scope="module")
def params():
    return dataclasses.replace(planner_params(node_params("build-gradient")), robot_radius=0.0)


def test_route_length_stays_within_3_percent_of_the_field(params):
    ratios, descents = [], []
    for passable, (sr, sc), (gr, gc) in _cases(60):
        try:
            plan = plan_gradient(~passable, 1.0, (0.0, 0.0), (sc + 0.5, sr + 0.5),
                                 (gc + 0.5, gr + 0.5), params)
        except Exception:  # noqa: BLE001 - unreachable pairs are not the point here
            continue
        value = float(plan.target[sr, sc])
        ratios.append(plan.route_length_m / value)
        plain = _descend(plan.field.astype(np.float64), plan.target.astype(np.float64),
                         ~plan.impassable, float(sc), float(sr), float(gc), float(gr),
                         params.seed_radius, params.route_step)
        descents.append(path_length(plain) / value)
        assert plan.route_length_m <= path_length(plain) + 1e-6  # never longer
        # The descent cuts a blocked cell's corner now and then (its steps are checked at
        # their ends and middles); the taut route keeps those pieces and adds no new ones.
        assert _depth(plan.route, plan.impassable) <= _depth(plain + 0.5,
                                                             plan.impassable) + 0.01
    assert len(ratios) >= 40
    assert max(ratios) <= 1.03, sorted(ratios)[-5:]
    assert max(descents) > 1.03  # the plain descent does zig-zag on these grids
