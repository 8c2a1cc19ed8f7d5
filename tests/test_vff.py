"""VFF: laser points, security rectangle, resultant force and command."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jde_runtime.config.params import node_params
from navigation.echo_memory import EchoMemory
from navigation.virtual_force_field import (
    SpeedGuard,
    VffParams,
    clearance_ahead,
    guarded_speed,
    in_security_area,
    laser_points,
    steer,
    vff_command,
    vff_resultant,
)
from schemas.body import vff_params

N = 360
INC = 2 * math.pi / N
MAX = 8.0


@pytest.fixture(scope="module")
def params() -> VffParams:
    return vff_params(node_params("vff"))


def scan_with(points_at: dict[float, float]) -> np.ndarray:
    """360-ray scan from angle −π with echoes {angle rad: range m}, no echo elsewhere."""
    ranges = np.full(N, MAX, np.float32)
    for angle, r in points_at.items():
        ranges[round((angle + math.pi) / INC) % N] = r
    return ranges


def test_laser_points_frame_and_no_echo():
    pts = laser_points(scan_with({0.0: 1.0, math.pi / 2: 2.0}), -math.pi, INC, MAX)
    assert len(pts) == 2
    assert sorted(map(tuple, np.round(pts, 6))) == [(0.0, 2.0), (1.0, 0.0)]


def test_security_rectangle_is_longer_at_the_front(params):
    area = params.security
    assert area.front > area.back
    between = 0.5 * (area.front + area.back)
    assert in_security_area([[between, 0.0]], area)  # ahead: inside
    assert not in_security_area([[-between, 0.0]], area)  # same distance behind: outside
    assert in_security_area([[-0.9 * area.back, 0.0]], area)
    assert in_security_area([[0.0, 0.9 * area.half_width]], area)
    assert not in_security_area([[0.0, -1.1 * area.half_width]], area)
    assert not in_security_area([[area.front * 1.05, 0.0]], area)
    assert not in_security_area(np.empty((0, 2)), area)


def test_resultant_points_away_from_a_close_obstacle(params):
    # goal straight ahead, obstacle close on the front-left → turn right
    pts = laser_points(scan_with({0.3: 0.4, 0.35: 0.4, 0.4: 0.4}), -math.pi, INC, MAX)
    force = vff_resultant(pts, 0.0, INC, params)
    assert force[1] < 0
    alone = vff_resultant(np.empty((0, 2)), 0.0, INC, params)
    assert alone == pytest.approx([1.0, 0.0])
    far = laser_points(scan_with({0.3: params.window + 0.5}), -math.pi, INC, MAX)
    assert vff_resultant(far, 0.0, INC, params) == pytest.approx([1.0, 0.0])
    # repulsion grows as 1/d²
    near1 = vff_resultant(laser_points(scan_with({math.pi: 0.5}), -math.pi, INC, MAX),
                          None, INC, params)
    near2 = vff_resultant(laser_points(scan_with({math.pi: 1.0}), -math.pi, INC, MAX),
                          None, INC, params)
    assert near1[0] == pytest.approx(4 * near2[0]) and near1[0] > 0


def test_vff_command_ready_slows_and_turns_away(params):
    field = np.tile(100.0 - np.arange(60, dtype=np.float32), (40, 1))  # goal far towards +x
    ranges = scan_with({a: 0.45 for a in np.linspace(0.05, 0.5, 10)})
    cmd = vff_command(ranges, -math.pi, INC, MAX, field, 0.1, (0.0, 0.0), (2.0, 2.0, 0.0),
                      0.3, 0.0, params)
    assert cmd.ready
    assert cmd.w < 0 and cmd.angle_error < 0
    clear = vff_command(scan_with({}), -math.pi, INC, MAX, field, 0.1, (0.0, 0.0),
                        (2.0, 2.0, 0.0), 0.3, 0.0, params)
    assert cmd.v < 0.3 + params.drive.max_dv  # slowed by the obstacle ahead
    assert not clear.ready and clear.direction == pytest.approx(0.0)
    assert clear.v > cmd.v
    assert clearance_ahead([[0.5, 0.1], [0.3, 2.0]], params.security.half_width) == \
        pytest.approx(math.hypot(0.5, 0.1))


def test_vff_slows_down_near_obstacles(params):
    field = np.tile(100.0 - np.arange(60, dtype=np.float32), (40, 1))
    drive_free = VffParams(**{**params.__dict__, "detour": False,  # straight at it
                              "drive": params.drive.__class__(**{**params.drive.__dict__,
                                                                  "drive_control": False})})
    speeds = []
    for d in (0.35, 0.6, 1.2):
        ranges = scan_with({0.0: d})
        speeds.append(vff_command(ranges, -math.pi, INC, MAX, field, 0.1, (0.0, 0.0),
                                  (2.0, 2.05, 0.0), 0.0, 0.0, drive_free).v)
    assert speeds[0] < speeds[1] < speeds[2]


def test_steer_never_points_back_against_the_attraction():
    # Repulsion straight back (an obstacle dead ahead): plain VFF would reverse or spin.
    pts = np.array([[0.5, 0.0]])
    for push in ([-3.0, 0.4], [-3.0, -0.4], [-0.2, 2.0], [-5.0, 0.0]):
        direction, _ = steer(0.0, np.array(push), pts, 0.25, 1.5)
        assert direction[0] > 0.0  # within 90° of the attraction (ahead)
    left, side = steer(0.0, np.array([-3.0, 1.5]), pts, 0.25, 1.5)
    assert left[1] > 1.5 and side == 0  # slides to the side the repulsion pushes to, more
    # Head-on: the side with the farther echoes, and the given side is kept.
    crowded_right = np.array([[0.5, 0.0], [0.3, -0.4], [0.2, -0.5], [2.0, 1.5]])
    direction, side = steer(0.0, np.array([-3.0, 0.0]), crowded_right, 0.25, 1.5)
    assert side == 1 and direction[1] > 0
    direction, side = steer(0.0, np.array([-3.0, 0.0]), crowded_right, 0.25, 1.5, side=-1)
    assert side == -1 and direction[1] < 0
    # Repulsion with the attraction (from behind) just adds up.
    assert steer(0.0, np.array([0.5, 0.2]), pts, 0.25, 1.5)[0] == pytest.approx([1.5, 0.2])


def test_steer_through_an_opening_only_centres():
    # Walls beside an opening the attraction points through (nothing within 0.25 m of the
    # line ahead): the opposing part is dropped and only the across part steers, no detour.
    jambs = np.array([[0.6, 0.45], [0.6, -0.5], [0.6, 0.8], [0.6, -0.9]])
    direction, side = steer(0.0, np.array([-3.0, -0.2]), jambs, 0.25, 1.5)
    assert side == 0 and direction == pytest.approx([1.0, -0.2])
    # The same repulsion with an echo on the way: a detour (head-on: to the freer side).
    direction, side = steer(0.0, np.array([-3.0, -0.2]), np.vstack((jambs, [[0.8, 0.1]])),
                            0.25, 1.5)
    assert direction[1] < -0.2 - 0.2 * 3.0 and direction[0] > 0.0


def test_echo_memory_keeps_only_what_left_the_view_and_forgets():
    memory = EchoMemory(duration=1.0, cell=0.05)
    memory.add(0.0, (0.0, 0.0, 0.0), np.array([[0.4, 0.0], [0.4, 0.01]]))  # one cell
    fov = (-math.pi / 2, math.pi / 2, math.radians(1.0))
    points, weights = memory.out_of_view((0.0, 0.0, 0.0), *fov)
    assert len(points) == 0  # still in view: the scan is the truth
    points, weights = memory.out_of_view((0.0, 0.0, math.pi), *fov)  # turned round
    assert len(points) == 1 and points[0] == pytest.approx([-0.4, -0.01], abs=0.01)
    assert weights[0] == pytest.approx(0.05 / (0.4 * math.radians(1.0)), rel=0.05)
    memory.add(1.5, (0.0, 0.0, math.pi), np.empty((0, 2)))  # 1.5 s later
    assert len(memory.out_of_view((0.0, 0.0, math.pi), *fov)[0]) == 0


def test_vff_passes_between_two_obstacles_instead_of_stopping(params):
    # Echoes on both sides ahead (a gap 0.6 m wide): the forces cancel across and oppose
    # the attraction; the robot must still advance straight through.
    field = np.tile(100.0 - np.arange(60, dtype=np.float32), (40, 1))
    sides = {math.atan2(y, x): math.hypot(x, y) for x in (0.4, 0.6, 0.8) for y in (0.3, -0.3)}
    drive_free = VffParams(**{**params.__dict__,
                              "drive": params.drive.__class__(**{**params.drive.__dict__,
                                                                  "drive_control": False})})
    cmd = vff_command(scan_with(sides), -math.pi, INC, MAX, field, 0.1, (0.0, 0.0),
                      (2.0, 2.05, 0.0), 0.0, 0.0, drive_free)
    assert cmd.ready and cmd.v > 0.0 and abs(cmd.angle_error) < 0.2


def _guard() -> SpeedGuard:
    return SpeedGuard(radius=0.25, margin=0.08, decel=2.0, reaction_s=0.15)


def test_speed_guard_never_drives_into_an_echo():
    wall = np.array([[0.9, y] for y in np.linspace(-0.5, 0.5, 11)])  # 0.9 m ahead
    fast = guarded_speed(wall, 1.5, 0.0, _guard())
    # Stopping from 1.5 m/s needs 0.79 m + 0.33 m: too far; a slower speed that stops in time.
    assert 0.0 < fast < 1.5
    travel = fast * 0.15 + fast ** 2 / (2 * 2.0)
    assert 0.9 - travel >= 0.25 + 0.08 - 1e-9
    # Far away it changes nothing; turning away from it (on a tight arc) is allowed faster.
    assert guarded_speed(wall + [3.0, 0.0], 1.5, 0.0, _guard()) == 1.5
    assert guarded_speed(wall, 1.5, 6.0, _guard()) > fast
    # Touching distance: only turning in place is left.
    assert guarded_speed(wall - [0.6, 0.0], 0.5, 0.0, _guard()) == 0.0


def test_speed_guard_lets_the_robot_slide_along_a_wall():
    side_wall = np.array([[x, 0.3] for x in np.linspace(-0.5, 3.0, 36)])  # 0.05 m from the edge
    assert guarded_speed(side_wall, 0.6, 0.0, _guard()) == 0.6  # parallel: never closer
    assert guarded_speed(side_wall, 0.6, 1.0, _guard()) < 0.6  # turning into it: slower
