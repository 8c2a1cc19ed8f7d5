"""A robot that is not a disc (robot.footprint): the description's checks, the body's
geometry against distances computed here independently, the simulator's contacts and the
records' clearance with the polygon, the drivers' and the planner's sizes, and a whole run in
the in-process loop that reaches its goal without touching anything."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.barn_worlds import write_solid_map
from harness.local import LocalRuntime
from harness.local_stack import navigate
from jde_runtime.config.params import apply_overrides, node_params
from jde_runtime.config.robot_body import RobotSpec, overrides
from jde_runtime.wire.keys import Keys
from maps import OccupancyMap
from navigation.footprint import Footprint, as_corners, body_gap, guarded_turn
from navigation.virtual_force_field import SpeedGuard, guarded_speed
from robot_interface.messages import LaserScan
from schemas.body import planner_choices, vff_params
from simulator.drive import DriveParams
from simulator.engine import SimConfig, Simulation, reset_request
from simulator.world import World

HALF_LENGTH, HALF_WIDTH = 0.23, 0.21  # m: the 0.46 × 0.42 m Jackal of BARN
JACKAL = [[HALF_LENGTH, HALF_WIDTH], [-HALF_LENGTH, HALF_WIDTH], [-HALF_LENGTH, -HALF_WIDTH],
          [HALF_LENGTH, -HALF_WIDTH]]
OUTER = math.hypot(HALF_LENGTH, HALF_WIDTH)


def box_gap(x: float, y: float) -> float:
    """m from (x, y) to the centred HALF_LENGTH × HALF_WIDTH box, negative inside: the
    textbook formula, not the polygon code."""
    dx, dy = abs(x) - HALF_LENGTH, abs(y) - HALF_WIDTH
    return math.hypot(max(dx, 0.0), max(dy, 0.0)) + min(max(dx, dy), 0.0)


SHIPPED = node_params("robot")  # the shipped robot: a disc


def test_the_description_takes_a_convex_polygon_round_the_centre_only():
    robot = RobotSpec.from_section({**SHIPPED, "footprint": list(reversed(JACKAL))})  # clockwise
    assert robot.footprint == tuple(map(tuple, JACKAL))  # made counter-clockwise
    assert robot.outer_radius == pytest.approx(OUTER)
    assert (robot.front, robot.back, robot.half_width) == (HALF_LENGTH, HALF_LENGTH, HALF_WIDTH)
    disc = RobotSpec.from_section({**SHIPPED, "radius": 0.3})
    assert (disc.outer_radius, disc.front, disc.back, disc.half_width) == (0.3,) * 4
    for bad, says in (([[1, 0], [0, 1]], "at least 3"), ([[0, 0], [1, 0], [0, 1]], "inside"),
                      ([[1, 1], [-1, 1], [1, -1], [-1, -1]], "convex"),
                      ([[1, 0], [0, 1], [-1, math.nan]], "corner"), ("square", "list")):
        with pytest.raises(ValueError, match=says):
            RobotSpec.from_section({**SHIPPED, "footprint": bad})
    # Through --param, as jde up and jde-eval hand a scenario's robot to every process.
    params = apply_overrides(node_params("vff"), overrides({"footprint": JACKAL}), node="vff")
    assert RobotSpec.from_params(params).footprint == tuple(map(tuple, JACKAL))


def test_the_gap_to_the_polygon_is_the_distance_to_its_edge():
    footprint = Footprint.of(0.5, JACKAL)
    points = np.random.default_rng(21).uniform(-0.8, 0.8, (2000, 2))
    expected = [box_gap(x, y) for x, y in points]
    assert footprint.gaps(points) == pytest.approx(expected, abs=1e-9)
    # The kernel of the guards, one point at a time, says the same.
    assert [body_gap(x, y, footprint.corners, 0.5) for x, y in points[:300]] == pytest.approx(
        expected[:300], abs=1e-9)
    disc = Footprint.of(0.25)
    assert disc.gaps(points) == pytest.approx(np.hypot(*points.T) - 0.25)


def first_scan(tmp_path, heading: float) -> LaserScan:
    """The simulator's first scan in a 4 × 4 m room whose east wall's face is at x = 3.0 m,
    the Jackal at (2.5, 2.0) heading ``heading``."""
    solid = np.zeros((80, 80), bool)
    solid[:, 60:] = True  # 0.05 m cells: x ≥ 3.0 m is wall
    room = write_solid_map(solid, "room", tmp_path, 0.05)
    params = {**node_params("simulator"), "laser_noise": 0.0, "robot.footprint": JACKAL}
    scans: list[LaserScan] = []
    simulation = Simulation(SimConfig.from_params(params), Keys("robot"),
                            lambda _key, message: scans.append(message)
                            if isinstance(message, LaserScan) else None)
    reply = simulation.configure(reset_request(str(room), (2.5, 2.0, heading)))
    assert reply.ok, reply.error
    while not scans:
        simulation.step()
    return scans[0]


@pytest.mark.parametrize("heading, edge", [(0.0, HALF_LENGTH), (math.pi / 2, HALF_WIDTH),
                                           (math.pi / 4, OUTER * math.cos(
                                               math.pi / 4 - math.atan2(HALF_WIDTH,
                                                                        HALF_LENGTH)))])
def test_the_scan_clearance_is_measured_from_the_polygon(tmp_path, heading, edge):
    """The wall 0.5 m from the centre: the record's clearance is 0.5 m minus the body's reach
    toward the wall at that heading (its front, its side, its corner)."""
    scan = first_scan(tmp_path, heading)
    footprint = Footprint.of(0.25, JACKAL)
    clearance = footprint.scan_clearance(scan.ranges_array(), scan.angle_min,
                                         scan.angle_increment, scan.range_max)
    assert clearance == pytest.approx(0.5 - edge, abs=0.01)
    disc = Footprint.of(0.25).scan_clearance(scan.ranges_array(), scan.angle_min,
                                             scan.angle_increment, scan.range_max)
    assert disc == pytest.approx(0.25, abs=0.01)  # the positive control: a disc's 0.5 − 0.25


@pytest.mark.parametrize("footprint, reach", [(JACKAL, HALF_LENGTH), ((), 0.25)])
def test_the_simulated_body_touches_the_wall_with_its_own_edge(footprint, reach):
    """Driven at a wall, the robot's first contact comes when its front (the polygon's
    0.23 m, the disc's 0.25 m) reaches the wall's face."""
    solid = np.zeros((40, 40), bool)
    solid[:, 30:] = True  # x ≥ 3.0 m
    occupancy = OccupancyMap("room", "room", 0.1, (0.0, 0.0, 0.0), solid, np.zeros_like(solid))
    world = World(occupancy, DriveParams(radius=0.25, footprint=tuple(map(tuple, footprint))),
                  (2.0, 2.0, 0.0))
    first = None
    for step in range(400):
        world.robot.command(0.3, 0.0, "test", world.time)
        world.step(0.01)
        events = world.take_collisions()
        if events:
            first = world.robot.pose[0], events[0]
            break
        assert step < 399, "no contact"
    x, event = first
    assert x == pytest.approx(3.0 - reach, abs=0.01)
    assert event.other == "wall" and event.x == pytest.approx(3.0, abs=0.01)


def test_the_drivers_and_the_planner_size_themselves_on_the_polygon():
    body = overrides({"footprint": JACKAL})
    vff = vff_params(apply_overrides(node_params("vff"), body, node="vff"))
    disc = vff_params(node_params("vff"))
    reaches = node_params("vff")
    assert vff.security.front == pytest.approx(HALF_LENGTH + reaches["security_front_reach"])
    assert vff.security.back == pytest.approx(HALF_LENGTH + reaches["security_back_reach"])
    assert vff.security.half_width == pytest.approx(HALF_WIDTH
                                                    + reaches["security_side_margin"])
    assert disc.security.front == pytest.approx(0.25 + reaches["security_front_reach"])
    planner = apply_overrides(node_params("build-gradient"), body, node="build-gradient")
    radii = [p.robot_radius for p in planner_choices(planner)]
    margin = max(planner["inflation_margin"], 0.10)
    assert radii == pytest.approx([OUTER + margin, OUTER + 0.05, HALF_WIDTH + 0.05])
    assert len(planner_choices(node_params("build-gradient"))) == 2  # a disc: two


def least_gap_on_arc(point: tuple[float, float], v: float, w: float) -> float:
    """The box's least gap to ``point`` along the stopping arc (0.2 s, then 2 m/s²), sampled
    finely here: the test's own account of where the body goes."""
    travel, curvature, least = v * 0.2 + v * v / 4.0, w / v, math.inf
    for d in np.linspace(0.0, travel, 400):
        heading = curvature * d
        x, y = ((math.sin(heading) / curvature, (1 - math.cos(heading)) / curvature)
                if curvature else (d, 0.0))
        dx, dy = point[0] - x, point[1] - y
        c, s = math.cos(heading), math.sin(heading)
        least = min(least, box_gap(c * dx + s * dy, c * dy - s * dx))
    return least


def test_the_speed_guard_keeps_the_polygon_off_the_echoes():
    """An echo straight ahead: the guard lets the body's front (0.23 m), not a disc of its
    half width (0.21 m), come within the margin; an echo beside the front corner: passed
    driving straight, but a sharp left turn swings the corner into it."""
    guard = SpeedGuard(radius=HALF_WIDTH, margin=0.05, decel=2.0, reaction_s=0.2,
                       footprint=tuple(map(tuple, JACKAL)))
    disc = SpeedGuard(radius=HALF_WIDTH, margin=0.05, decel=2.0, reaction_s=0.2)
    v = 0.5
    travel = v * 0.2 + v * v / 4.0
    ahead = np.array([[HALF_WIDTH + 0.05 + travel + 0.01, 0.0]])  # beyond the disc's reach
    assert least_gap_on_arc(tuple(ahead[0]), v, 0.0) < 0.05
    assert guarded_speed(ahead, v, 0.0, guard) < v
    assert guarded_speed(ahead, v, 0.0, disc) == v  # the positive control
    clear = np.array([[HALF_LENGTH + 0.05 + travel + 0.01, 0.0]])
    assert guarded_speed(clear, v, 0.0, guard) == v
    side = (0.16, 0.30)
    assert least_gap_on_arc(side, v, 0.0) > 0.05 and least_gap_on_arc(side, v, 2.0) < 0.0
    assert guarded_speed(np.array([side]), v, 0.0, guard) == v
    slowed = guarded_speed(np.array([side]), v, 2.0, guard)
    assert slowed < v
    assert slowed == 0.0 or least_gap_on_arc(side, slowed, 2.0) > 0.0


def test_a_polygon_robot_reaches_its_goal_without_contact(tmp_path):
    """The Jackal from office room N1 to N2 through the 0.95 m passage between them: its
    0.42 m width passes with room to spare on each side, and nothing is touched."""
    runtime = LocalRuntime.registered(traces=tmp_path, robot={"footprint": JACKAL})
    assert runtime.sim.config.robot.footprint == tuple(map(tuple, JACKAL))
    goal = (9.5, 19.475)
    run = navigate(runtime, "office", (6.5, 19.475, 0.0), goal, timeout_s=60.0)
    assert (run.status.phase, run.status.reason) == ("arrived", ""), run.status
    assert math.dist((run.poses[-1].x, run.poses[-1].y), goal) < 0.6
    assert not run.collisions, run.collisions
    # In the passage the polygon's edge is at most (0.95 − 0.42) / 2 m from a wall.
    assert 0.0 < run.min_clearance() <= (0.95 - 2 * HALF_WIDTH) / 2 + 0.02


def test_turning_in_place_keeps_the_corners_off_the_echoes():
    """An echo just beside the rear right corner: a left turn swings that corner into it
    (checked here by turning the box), so the turn is slowed or stopped; a right turn swings
    it away, and a disc turns freely."""
    corners = as_corners(JACKAL)
    echo = np.array([[-0.12, -0.27]])  # inside the circle the corners sweep
    assert box_gap(*echo[0]) > 0.04

    def gap_after(turn: float) -> float:
        c, s = math.cos(turn), math.sin(turn)  # the echo in the body's frame once turned
        return box_gap(c * echo[0, 0] + s * echo[0, 1], c * echo[0, 1] - s * echo[0, 0])

    assert gap_after(0.4) < 0.0 < min(gap_after(-a) for a in np.linspace(0.0, 1.0, 50))
    left = guarded_turn(echo, 1.5, corners, 0.03, 0.1, 6.0)
    assert 0.0 <= left < 1.5
    turned = abs(left) * 0.1 + left * left / 12.0
    assert min(gap_after(a) for a in np.linspace(0.0, turned, 50)) > 0.0
    assert guarded_turn(echo, -1.5, corners, 0.03, 0.1, 6.0) == -1.5
    assert guarded_turn(echo, 1.5, as_corners(()), 0.03, 0.1, 6.0) == 1.5
    assert guarded_turn(np.array([[0.0, -1.0]]), 1.5, corners, 0.03, 0.1, 6.0) == 1.5
