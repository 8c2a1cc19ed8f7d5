"""In-process simulator tests (no Zenoh): drive dynamics, walls, laser, movers, collisions,
watchdog, pacing and reconfiguration."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import Clock, MotorCommand
from maps import OccupancyMap, load_map
from robot_interface.messages import Collision, LaserScan, Pose
from simulator.drive import DriveParams, drive_step
from simulator.engine import SimConfig, Simulation, encode, reset_request
from simulator.laser import Laser, LaserParams
from simulator.movers import MoverPath
from simulator.sim_clock import Pacer
from simulator.sim_messages import MoverSpec, SimReset
from simulator.walls import merge_rectangles
from simulator.world import World

RES = 0.05  # m


def room(width_m: float = 10.0, height_m: float = 6.0) -> OccupancyMap:
    """A closed room: 0.2 m walls on the border; free inside x ∈ [0.2, W-0.2)."""
    rows, cols = round(height_m / RES), round(width_m / RES)
    occupied = np.zeros((rows, cols), dtype=bool)
    occupied[:4, :] = occupied[-4:, :] = True
    occupied[:, :4] = occupied[:, -4:] = True
    return OccupancyMap("room", "room", RES, (0.0, 0.0, 0.0), occupied,
                        np.zeros_like(occupied))


def run(world: World, seconds: float, v: float, w: float, dt: float = 0.01,
        command_every: int = 5) -> list[tuple[float, float, float, float]]:
    """Drive with a fresh (v, w) command every few steps; (t, v, u, w) after each step."""
    trace = []
    for i in range(round(seconds / dt)):
        if i % command_every == 0:
            world.robot.command(v, w, "test", world.time)
        world.step(dt)
        trace.append((world.time, world.robot.v, world.robot.u, world.robot.w))
    return trace


# --- drive -----------------------------------------------------------------------------
def test_step_command_has_bounded_acceleration() -> None:
    params = DriveParams()
    world = World(room(), params, (1.0, 3.0, 0.0))
    trace = np.array(run(world, 2.0, 2.0, 0.0))
    speeds = trace[:, 1]
    accel = np.diff(np.concatenate([[0.0], speeds])) / 0.01
    assert accel.max() <= params.accel * 1.01
    assert speeds[49] == pytest.approx(0.75, abs=0.03)  # 0.5 s × 1.5 m/s²
    assert speeds[-1] == pytest.approx(2.0, abs=1e-6) and params.max_speed >= 1.8
    world.robot.command(0.0, 3.0, "test", world.time)
    world.step(0.01)
    assert world.robot.w == pytest.approx(params.angular_accel * 0.01, rel=0.01)


def test_sharp_turn_at_speed_drifts_and_slow_turn_does_not() -> None:
    params = DriveParams()
    v, u, w = 2.0, 0.0, 3.0  # asks 6 m/s² of centripetal acceleration, more than the grip
    lateral = []
    for _ in range(50):
        heading = w * 0.01
        v, u = (v * math.cos(heading) + u * math.sin(heading),
                -v * math.sin(heading) + u * math.cos(heading))
        v, u, w = drive_step(v, u, w, 2.0, 3.0, 0.01, params)
        lateral.append(abs(u))
    assert max(lateral) > 0.1  # m/s of sideways slip: the base drifts
    v, u, w = 0.5, 0.0, 0.5
    for _ in range(50):
        heading = w * 0.01
        v, u = (v * math.cos(heading) + u * math.sin(heading),
                -v * math.sin(heading) + u * math.cos(heading))
        v, u, w = drive_step(v, u, w, 0.5, 0.5, 0.01, params)
        assert abs(u) < 1e-3


def test_abrupt_reversal_overshoots() -> None:
    params = DriveParams()
    world = World(room(), params, (2.0, 3.0, 0.0))
    run(world, 1.5, 2.0, 0.0)
    x_at_reversal = world.robot.pose[0]
    xs = []
    for i in range(200):
        if i % 5 == 0:
            world.robot.command(-0.5, 0.0, "test", world.time)
        world.step(0.01)
        xs.append(world.robot.pose[0])
    # Braking from 2 m/s at 2.5 m/s² carries the robot 0.8 m on before it backs up.
    overshoot = max(xs) - x_at_reversal
    assert overshoot == pytest.approx(2.0 ** 2 / (2 * params.brake), abs=0.03)
    assert xs[-1] < max(xs) - 0.3 and world.robot.v == pytest.approx(-0.5)


def test_watchdog_brakes_to_a_stop() -> None:
    params = DriveParams()
    world = World(room(), params, (2.0, 3.0, 0.0), watchdog_s=0.3)
    run(world, 1.0, 1.0, 0.0)
    last_command = world.time - 0.05  # the last command of run() was 5 steps ago
    assert world.robot.v == pytest.approx(1.0)
    speeds = []
    while world.time < last_command + 1.2:
        world.step(0.01)
        speeds.append((world.time - last_command, world.robot.v))
    held = [v for t, v in speeds if t <= 0.3]
    assert min(held) == pytest.approx(1.0)  # still commanded within 300 ms
    stopped_at = next(t for t, v in speeds if v == 0.0)
    assert 0.3 < stopped_at <= 0.3 + 1.0 / params.brake + 0.03
    assert world.robot.stopped


# --- walls and collisions --------------------------------------------------------------
def test_walls_are_few_rectangles_covering_the_grid_exactly() -> None:
    office = load_map("office")
    rects = merge_rectangles(office.solid)
    assert len(rects) < 200
    cover = np.zeros(office.solid.shape, dtype=int)
    for r0, c0, r1, c1 in rects:
        cover[r0:r1, c0:c1] += 1
    assert np.array_equal(cover, office.solid.astype(int))


def test_wall_collision_is_reported_once_with_place_and_kind() -> None:
    world = World(room(), DriveParams(), (8.0, 3.0, 0.0))
    run(world, 3.0, 1.0, 0.0)
    events = world.take_collisions()
    assert len(events) == 1 and world.collisions == 1
    event = events[0]
    assert event.other == "wall" and event.count == 1
    assert event.x == pytest.approx(9.8, abs=0.05) and event.y == pytest.approx(3.0, abs=0.05)
    assert world.robot.pose[0] < 9.8 - 0.25 + 0.03  # the wall held the robot


def test_mover_and_intruder_collisions() -> None:
    # The intruder comes down onto the robot at t ≈ 3 s, the cart from the west at ≈ 4.5 s.
    mover = MoverSpec(name="cart", shape="box", size=[0.6, 0.4], path=[[1.0, 3.0], [8.0, 3.0]],
                      speed=1.0, loop=False)
    world = World(room(), DriveParams(), (6.0, 3.0, 0.0), movers=[mover],
                  intruder=(6.0, 5.0, -math.pi / 2))
    for _ in range(600):
        world.intruder.command(0.5, 0.0, "teleop", world.time)
        world.step(0.01)
    others = [event.other for event in world.take_collisions()]
    assert "mover:cart" in others and "intruder" in others


# --- laser -----------------------------------------------------------------------------
def test_laser_against_a_wall_at_a_known_distance() -> None:
    occupancy = room()
    laser = Laser(LaserParams(beams=181, fov_deg=180.0, range_max=20.0), occupancy.solid, RES,
                  (0.0, 0.0))
    ranges = laser.scan(3.0, 3.0, 0.0, np.zeros((0, 3)), np.zeros((0, 5)))
    angles = LaserParams(beams=181, fov_deg=180.0).angles()
    assert ranges[90] == pytest.approx(6.8, abs=1e-5)  # wall face at x = 9.8
    for i in range(70, 111):  # beams within ±20°: they hit the east wall
        assert ranges[i] == pytest.approx(6.8 / math.cos(angles[i]), abs=1e-4)
    assert ranges[0] == pytest.approx(2.8, abs=1e-5)  # straight right: wall face at y = 0.2
    assert ranges[180] == pytest.approx(2.8, abs=1e-5)  # left: wall face at y = 5.8
    short = Laser(LaserParams(beams=3, fov_deg=180.0, range_max=4.0), occupancy.solid, RES,
                  (0.0, 0.0)).scan(3.0, 3.0, 0.0, np.zeros((0, 3)), np.zeros((0, 5)))
    assert short.tolist() == pytest.approx([2.8, 4.0, 2.8])  # no echo → range_max


def test_laser_sees_circles_and_rotated_boxes_exactly() -> None:
    occupancy = room()
    laser = Laser(LaserParams(beams=3, fov_deg=90.0, range_max=20.0), occupancy.solid, RES,
                  (0.0, 0.0))
    circles = np.array([[5.0, 3.0, 0.5]])
    ranges = laser.scan(3.0, 3.0, 0.0, circles, np.zeros((0, 5)))
    assert ranges[1] == pytest.approx(1.5, abs=1e-5)
    boxes = np.array([[5.0, 3.0, 0.5, 0.25, math.pi / 2]])  # long side across the beam
    ranges = laser.scan(3.0, 3.0, 0.0, np.zeros((0, 3)), boxes)
    assert ranges[1] == pytest.approx(1.75, abs=1e-5)
    boxes = np.array([[5.0, 3.0, 0.5, 0.5, math.pi / 4]])  # a corner toward the robot
    ranges = laser.scan(3.0, 3.0, 0.0, np.zeros((0, 3)), boxes)
    assert ranges[1] == pytest.approx(2.0 - 0.5 * math.sqrt(2), abs=1e-5)


def test_a_moving_box_shows_up_in_the_scan() -> None:
    config = SimConfig(laser=LaserParams(beams=181, fov_deg=180.0, range_max=8.0))
    box = MoverSpec(name="box", shape="box", size=[0.6, 0.4], path=[[5.0, 1.0], [5.0, 5.0]],
                    speed=1.0, loop=False)
    sim = Simulation(config, Keys("t"), lambda key, message: None)
    assert sim.configure(SimReset(map="", pose=[2.0, 3.0, 0.0], movers=[box])).ok is False
    sim = _room_sim(config, [box])
    ahead = []
    for _ in range(400):
        sim.step()
        ahead.append(sim.scan()[90])
    ahead = np.array(ahead)
    # The box (0.6 long along its path, so 0.4 across) crosses the beam at y = 3 near t = 2 s.
    assert ahead.min() == pytest.approx(3.0 - 0.2, abs=1e-4)
    assert ahead[0] == pytest.approx(7.8, abs=1e-4) and ahead[-1] == pytest.approx(7.8, abs=1e-4)
    crossing = np.flatnonzero(ahead < 7.0) * 0.01 + 0.01
    assert 1.5 < crossing.min() < crossing.max() < 2.5


def test_laser_noise_is_gaussian_and_seeded() -> None:
    occupancy = room()
    params = LaserParams(beams=2000, fov_deg=10.0, range_max=20.0, noise=0.05)
    clean = Laser(LaserParams(beams=2000, fov_deg=10.0, range_max=20.0), occupancy.solid, RES,
                  (0.0, 0.0)).scan(3.0, 3.0, 0.0, np.zeros((0, 3)), np.zeros((0, 5)))
    scans = [Laser(params, occupancy.solid, RES, (0.0, 0.0), np.random.default_rng(3))
             .scan(3.0, 3.0, 0.0, np.zeros((0, 3)), np.zeros((0, 5))) for _ in range(2)]
    assert np.array_equal(scans[0], scans[1])
    error = scans[0] - clean
    assert np.std(error) == pytest.approx(0.05, rel=0.1) and abs(np.mean(error)) < 0.01


def test_full_circle_does_not_repeat_a_beam() -> None:
    angles = LaserParams(beams=360, fov_deg=360.0).angles()
    assert angles[0] == pytest.approx(-math.pi)
    assert angles[-1] - angles[0] == pytest.approx(2 * math.pi * 359 / 360)


# --- movers ----------------------------------------------------------------------------
def test_mover_paths() -> None:
    back_and_forth = MoverPath([[0, 0], [2, 0]], speed=1.0, loop=True)
    assert back_and_forth.at(1.0)[:2] == pytest.approx((1.0, 0.0))
    assert back_and_forth.at(3.0)[:2] == pytest.approx((1.0, 0.0))
    assert back_and_forth.at(3.0)[2] == pytest.approx(math.pi)
    assert back_and_forth.at(4.5)[:2] == pytest.approx((0.5, 0.0))
    once = MoverPath([[0, 0], [0, 1], [1, 1]], speed=0.5, loop=False)
    assert once.at(3.0)[:2] == pytest.approx((0.5, 1.0))
    assert once.at(100.0)[:2] == pytest.approx((1.0, 1.0))


# --- simulation: messages, reconfiguration, pacing -------------------------------------
def _room_sim(config: SimConfig, movers: list[MoverSpec],
              sink: list | None = None) -> Simulation:
    sim = Simulation(config, Keys("t"),
                     (lambda key, message: sink.append((key, message))) if sink is not None
                     else (lambda key, message: None))
    sim._resolve_map = lambda name: sim.map or room()  # a synthetic map for in-process tests
    assert sim.configure(SimReset(map="room", pose=[2.0, 3.0, 0.0], movers=movers)).ok
    return sim


def test_simulation_emits_at_sim_rates_and_encodes_like_the_protocol() -> None:
    sink: list = []
    sim = _room_sim(SimConfig(), [], sink)
    sink.clear()
    for _ in range(100):  # 1 s
        if sim.steps % 10 == 0:
            sim.command(MotorCommand(v=1.0, w=0.0, source="vff"))
        sim.step()
    keys = Keys("t")
    kinds = [key for key, _ in sink]
    assert kinds.count(keys.clock) == 50 and kinds.count(keys.pose) == 20
    assert kinds.count(keys.laser) == 10
    scans = [m for k, m in sink if k == keys.laser]
    assert [s.seq for s in scans] == list(range(1, 11))
    assert scans[-1].stamp == pytest.approx(1.0) and scans[-1].x > 2.0
    pose = [m for k, m in sink if k == keys.pose][-1]
    assert pose.controller == "vff" and pose.v > 0.5
    for message in (scans[0], pose, Clock(stamp=1.0, rate=2.0, run=3),
                    Collision(stamp=1.0, count=1, x=2.0, y=3.0, other="wall")):
        assert encode(message) == message.encode()
        assert type(message).decode(encode(message)) == message
    assert isinstance(scans[0], LaserScan) and isinstance(pose, Pose)


def test_reset_is_validated_and_a_refusal_changes_nothing() -> None:
    sink: list = []
    sim = Simulation(SimConfig(), Keys("t"), lambda key, message: sink.append(message))
    first = sim.configure(reset_request("small", (1.5, 1.5, 0.0)))
    assert first.ok and first.run == 0 and first.map_version == 1
    for _ in range(50):
        sim.step()
    bad = [reset_request("atlantis"), reset_request("small", (3.0, 5.5, 0.0)),
           reset_request("small", (20.0, 1.0, 0.0)),
           SimReset(pose=[1.5, 1.5, 0.0], movers=[MoverSpec(shape="box", size=[0.5])])]
    for request in bad:
        reply = sim.configure(request)
        assert not reply.ok and reply.error and reply.run == 0
        assert sim.time == pytest.approx(0.5)
    assert "atlantis" in sim.configure(bad[0]).error
    assert "inside a wall" in sim.configure(bad[1]).error
    again = sim.configure(SimReset(pose=[8.0, 4.0, 1.0]))
    assert again.ok and again.run == 1 and again.map_version == 1 and sim.time == 0.0
    other = sim.configure(reset_request("office"))
    assert other.ok and other.map_version == 2 and sim.grid_message().version == 2
    assert not sim.map.blocked(*sim.world.robot.pose[:2])  # default pose is free
    clocks = [m for m in sink if isinstance(m, Clock)]
    assert clocks[-1].run == 2 and clocks[-1].stamp == 0.0


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += seconds


@pytest.mark.parametrize("rate", [1.0, 10.0])
def test_pacer_keeps_the_rate(rate: float) -> None:
    clock = FakeClock()
    pacer = Pacer(rate, sleep=clock.sleep, clock=clock)
    sim_time = 0.0
    for _ in range(500):
        sim_time += 0.01
        clock.now += 0.0002  # the cost of a step
        pacer.pace(sim_time)
    assert sim_time / clock.now == pytest.approx(rate, rel=0.01)
    assert pacer.measured_rate() == pytest.approx(rate, rel=0.02)


def test_pacer_as_fast_as_possible_never_sleeps() -> None:
    clock = FakeClock()
    pacer = Pacer(0.0, sleep=lambda s: pytest.fail("slept"), clock=clock)
    for i in range(1, 200):
        clock.now += 0.0001
        pacer.pace(i * 0.01)
    assert pacer.measured_rate() == pytest.approx(100.0, rel=0.01)


def _reference_range(solid: np.ndarray, x: float, y: float, angle: float,
                     range_max: float) -> float:
    """Brute force: the nearest ray/box intersection over every solid cell, or the exit
    from the map (outside is solid)."""
    dx, dy = math.cos(angle), math.sin(angle)
    rows, cols = np.nonzero(solid)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.stack([(cols * RES - x) / dx, ((cols + 1) * RES - x) / dx])
        ty = np.stack([(rows * RES - y) / dy, ((rows + 1) * RES - y) / dy])
    near = np.maximum(tx.min(axis=0), ty.min(axis=0))
    far = np.minimum(tx.max(axis=0), ty.max(axis=0))
    hits = near[(near <= far) & (far >= 0)]
    exits = [t for t in ((solid.shape[1] * RES - x) / dx if dx > 0 else -x / dx if dx < 0
                         else math.inf,
                         (solid.shape[0] * RES - y) / dy if dy > 0 else -y / dy if dy < 0
                         else math.inf)]
    return min(range_max, min(exits), float(hits.min()) if hits.size else math.inf)


def test_accelerated_raycasting_matches_plain_marching() -> None:
    rng = np.random.default_rng(7)
    solid = rng.random((120, 160)) < 0.03  # scattered single-cell obstacles
    solid[40:80, 60:62] = True
    occupancy = OccupancyMap("rand", "rand", RES, (0.0, 0.0, 0.0), solid, np.zeros_like(solid))
    params = LaserParams(beams=72, fov_deg=360.0, range_max=6.0)
    laser = Laser(params, solid, RES, (0.0, 0.0))
    checked = 0
    while checked < 15:
        x, y = rng.uniform(0.0, 8.0), rng.uniform(0.0, 6.0)
        if occupancy.blocked(x, y):
            continue
        theta = rng.uniform(-math.pi, math.pi)
        ranges = laser.scan(x, y, theta, np.zeros((0, 3)), np.zeros((0, 5)))
        for angle, measured in zip(params.angles(), ranges, strict=True):
            expected = _reference_range(solid, x, y, theta + angle, params.range_max)
            assert measured == pytest.approx(expected, abs=1e-4)
        checked += 1
