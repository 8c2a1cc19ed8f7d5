"""Give-Way's algorithm: threats on the robot's way, wall-bounded predictions, and the motion
it picks in a corridor (step aside for someone coming, do not wait in his way)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from jde_runtime.config.params import node_params
from navigation.gradient import GradientParams, plan_gradient
from navigation.yield_planning import (
    Mover,
    body_gaps,
    choose,
    predict,
    simulate,
    spread_radius,
    stopped_at,
    threat,
)
from schemas.body import give_way_params

RES = 0.05
ORIGIN = (0.0, 0.0)


@pytest.fixture(scope="module")
def params():
    return give_way_params(node_params("give-way"))


@pytest.fixture(scope="module")
def corridor():
    """A 2.5 m wide corridor along +x (free y 1-3.5 m, x 0.5-19.5 m), goal at its east end:
    (field, wall echoes along both sides)."""
    occupied = np.ones((90, 400), bool)
    occupied[20:70, 10:390] = False
    plan_params = GradientParams(robot_radius=0.35, obstacle_influence=0.6, obstacle_peak=0.5,
                                 stop_at_start=False, stop_margin=2.0, seed_radius=3.0,
                                 route_step=0.5)
    field = plan_gradient(occupied, RES, ORIGIN, (1.0, 2.25), (19.0, 2.25), plan_params).field
    xs = np.arange(0.5, 19.5, 0.05)
    walls = np.vstack((np.column_stack((xs, np.full(len(xs), 1.0))),
                       np.column_stack((xs, np.full(len(xs), 3.5)))))
    return field, walls


def test_threat_only_from_what_comes_closer(params):
    course = np.array([[0.0, 0.0], [10.0, 0.0]])
    oncoming = Mover(4.0, 0.0, -1.0, 0.0, 0.3)
    assert threat(course, 1.0, [oncoming], params) < 0.0  # head on: they meet
    aside = Mover(6.0, 3.0, -1.0, 0.0, 0.3)
    assert threat(course, 1.0, [aside], params) > 2.0  # passes 3 m to the side
    leaving = Mover(1.0, 0.0, 2.0, 0.0, 0.3)  # ahead and faster than the robot
    assert threat(course, 0.5, [leaving], params) == math.inf
    # A robot standing still is still in the way: its course is taken at min_speed.
    assert threat(course, 0.0, [oncoming], params) < 0.0
    far = Mover(9.0, 0.0, -1.0, 0.0, 0.3)  # they would meet after the horizon
    assert threat(course, 1.0, [far], params) > params.threat_margin


def test_predictions_stop_at_walls(params, corridor):
    field, _ = corridor
    times = params.times
    walker = Mover(5.0, 2.25, 0.0, 1.0, 0.3)  # walking at the north wall
    free = predict([walker], times)
    walled = predict([walker], times, field, RES, ORIGIN)
    assert free[0, -1, 1] == pytest.approx(2.25 + times[-1])
    assert walled[:, :, 1].max() < 3.5  # it turned back before the wall
    assert walled[0, -1, 1] < walled[:, :, 1].max() - 0.5
    assert stopped_at([walker], times, field, RES, ORIGIN)[0] == pytest.approx(0.8, abs=0.25)


def test_a_walker_is_drawn_out_along_its_line_of_travel_only(params):
    """Where a walker will be along its way is uncertain (it may stop or turn round, and its
    tracked velocity lags a turn): the robot keeps clear of more of its line of travel, not
    of more of the room beside it."""
    walker = Mover(0.0, 0.0, 0.0, 0.4, 0.3)  # walking north
    times = params.times
    future = predict([walker], times)
    stops = np.full(1, math.inf)
    ahead = body_gaps(future[0] + (0.0, 1.0), [walker], future, times, stops, params)[0]
    beside = body_gaps(future[0] + (1.0, 0.0), [walker], future, times, stops, params)[0]
    bodies = params.radius + walker.radius + spread_radius([walker], times, stops, params)[0]
    assert beside == pytest.approx(1.0 - bodies)
    drawn_out = np.minimum(params.along_spread * times, params.max_along_spread)
    assert drawn_out[-1] > 0.0
    assert ahead == pytest.approx(1.0 - drawn_out - bodies)
    standing = Mover(0.0, 0.0, 0.0, 0.0, 0.3)  # no line of travel: grown alike all round
    still = predict([standing], times)
    assert body_gaps(still[0] + (0.0, 1.0), [standing], still, times, stops, params)[0] == (
        pytest.approx(1.0 - bodies))


def test_someone_coming_down_the_corridor_is_let_past(params, corridor):
    field, walls = corridor
    person = Mover(8.0, 2.25, -1.0, 0.0, 0.3)  # down the middle, at the robot
    choice = choose((4.0, 2.25, 0.0), 0.5, 0.0, [person], walls, field, RES, ORIGIN, params,
                    reference=0.0)
    assert choice.safe
    # The chosen motion leaves the middle: played out, the robot ends to one side, clear of
    # the person for the whole horizon and the standstill after it.
    motion = np.array([choice.motion])
    path = simulate((4.0, 2.25, 0.0), 0.5, 0.0, motion, params, reference=0.0)[0]
    future = predict([person], params.times, field, RES, ORIGIN)[0]
    gap = np.hypot(*(path - future).T) - 0.3 - params.radius
    assert gap.min() >= params.keep_margin - 1e-9
    assert abs(path[-1, 1] - 2.25) > 0.5
    assert 1.0 + params.radius < path[-1, 1] < 3.5 - params.radius  # not into a wall


def test_waiting_in_the_way_is_not_safe(params, corridor):
    field, walls = corridor
    person = Mover(6.0, 2.25, -1.0, 0.0, 0.3)
    standing = np.array([[0.0, 0.0, params.horizon_s, 0.0]])
    path = simulate((4.0, 2.25, 0.0), 0.0, 0.0, standing, params)[0]
    future = predict([person], params.times)[0]
    assert (np.hypot(*(path - future).T) - 0.55).min() < 0.0  # he would walk into it
    choice = choose((4.0, 2.25, 0.0), 0.0, 0.0, [person], walls, field, RES, ORIGIN, params,
                    reference=0.0)
    assert choice.motion != (0.0, 0.0, params.horizon_s, 0.0)


def test_a_command_chosen_now_acts_only_after_the_latency(params):
    """Until a command reaches the base the robot goes on as it moves: a stop chosen at 1 m/s
    still covers about latency × 1 m/s first."""
    stand = np.array([[0.0, 0.0, params.horizon_s, 0.0]])  # the sampled "stand still"
    quick = dataclasses.replace(params, latency_s=0.0)
    late = dataclasses.replace(params, latency_s=0.4)
    now = simulate((0.0, 0.0, 0.0), 1.0, 0.0, stand, quick)[0]
    delayed = simulate((0.0, 0.0, 0.0), 1.0, 0.0, stand, late)[0]
    assert delayed[-1, 0] - now[-1, 0] == pytest.approx(0.4, abs=0.05)
    assert delayed[1, 0] == pytest.approx(2 * params.step_s)  # still at 1 m/s after 2 steps


def test_the_compiled_least_gaps_are_the_least_of_body_gaps(params):
    """Give-Way's compiled loop against the numpy definition, on random paths and movers
    (walking and standing)."""
    from navigation.yield_planning import least_body_gaps

    rng = np.random.default_rng(5)
    times = params.times
    for _ in range(20):
        movers = [Mover(*rng.uniform(-5, 5, 2), *rng.choice([0.0, 1.0]) * rng.uniform(-2, 2, 2),
                        rng.uniform(0.2, 0.6)) for _ in range(int(rng.integers(1, 6)))]
        future = predict(movers, times)
        stops = np.where(rng.random(len(movers)) < 0.5, np.inf, rng.uniform(0, 2, len(movers)))
        paths = rng.uniform(-5, 5, (int(rng.integers(1, 30)), len(times), 2))
        expected = body_gaps(paths, movers, future, times, stops, params).min(axis=(1, 2))
        got = least_body_gaps(paths, movers, future, times, stops, params)
        assert got == pytest.approx(expected, abs=1e-9)


def test_a_fast_mover_is_kept_farther_from_and_fled_at_the_robots_pace(params):
    from navigation.yield_planning import candidates

    assert candidates(params)[:, 0].max() == pytest.approx(params.v_max)
    assert candidates(params, fast=True)[:, 0].max() == pytest.approx(params.fast_v_max)
    assert params.fast_v_max > params.v_max
    params = dataclasses.replace(params, fast_margin_s=0.3)
    times = params.times
    stops = np.full(1, math.inf)
    point = np.zeros((len(times), 2))
    for speed, extra in ((params.walking_speed, 0.0),
                         (2.0, params.fast_margin_s * (2.0 - params.walking_speed))):
        mover = Mover(0.0, 3.0, speed, 0.0, 0.5)  # passing 3 m away
        future = predict([mover], times)
        plain = dataclasses.replace(params, fast_margin_s=0.0)
        gaps = body_gaps(point, [mover], future, times, stops, params)[0]
        assert gaps == pytest.approx(body_gaps(point, [mover], future, times, stops,
                                               plain)[0] - extra)
