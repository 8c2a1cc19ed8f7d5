"""jde-sim as a process over Zenoh: sensors, clock rate, motors, watchdog input validation,
map and control queryables, intruder, latency stats, clean exit."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import zenoh

from jde_runtime.config.params import load_all
from jde_runtime.config.robot_body import ROBOT_NODE, RobotSpec
from jde_runtime.wire import runtime_messages as protocol
from jde_runtime.wire.keys import Keys
from maps import OccupancyMap, load_map
from robot_interface import messages as robot_messages
from simulator.sim_messages import SimReply, SimReset, SimStats
from tests.conftest import Processes, wait_until

STARTUP_S = 30.0  # s wall: first start compiles/loads numba caches


class Recorder:
    """Latest and all messages of some types on the simulator's keys."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self._lock = threading.Lock()
        self.messages: dict[str, list[tuple[float, object]]] = {}
        types = {keys.clock: protocol.Clock, keys.laser: robot_messages.LaserScan,
                 keys.pose: robot_messages.Pose,
                 keys.intruder_pose: robot_messages.Pose, keys.sim_stats: SimStats,
                 keys.collision: robot_messages.Collision}
        self._subs = [session.declare_subscriber(key, self._make(key, cls))
                      for key, cls in types.items()]

    def _make(self, key: str, cls: type):
        def receive(sample: zenoh.Sample) -> None:
            message = cls.decode(sample.payload.to_bytes())
            with self._lock:
                self.messages.setdefault(key, []).append((time.perf_counter(), message))
        return receive

    def all(self, key: str) -> list[tuple[float, object]]:
        with self._lock:
            return list(self.messages.get(key, []))

    def last(self, key: str):
        items = self.all(key)
        return items[-1][1] if items else None

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()


@pytest.fixture
def recorder(client: zenoh.Session, robot: str):
    rec = Recorder(client, Keys(robot))
    try:
        yield rec
    finally:
        rec.close()


def start_sim(processes: Processes, recorder: Recorder, keys: Keys, *args: str):
    process = processes.start("sim", "simulator.sim_service", *args)
    wait_until(lambda: recorder.last(keys.clock) or process.poll() is not None, STARTUP_S,
               what="the simulator's first protocol.Clock")
    assert process.poll() is None, processes.log("sim")
    return process


def query(client: zenoh.Session, key: str, payload: bytes | None = None) -> bytes:
    replies = list(client.get(key, payload=payload, timeout=10.0))
    assert replies and replies[0].ok is not None, f"no reply on {key}"
    return replies[0].ok.payload.to_bytes()


def measure_rate(recorder: Recorder, keys: Keys, seconds: float) -> float:
    start = len(recorder.all(keys.clock))
    time.sleep(seconds)
    clocks = recorder.all(keys.clock)[start:]
    # The slope of sim time over arrival time: delivery jitter at the ends averages out.
    walls = np.array([wall for wall, _ in clocks])
    stamps = np.array([clock.stamp for _, clock in clocks])
    return float(np.polyfit(walls - walls[0], stamps, 1)[0])


def busy_fraction(pid: int, measure: Callable[[], float]) -> tuple[float, float]:
    """``measure()``'s result, and the share of the wall time it took that the simulator's
    stepping (main) thread was running or waiting for a core (``/proc/PID/task/PID/
    schedstat``: ns on a CPU, ns runnable on a run queue)."""
    def ticks() -> tuple[float, int]:
        fields = Path(f"/proc/{pid}/task/{pid}/schedstat").read_text().split()
        return time.perf_counter(), int(fields[0]) + int(fields[1])
    wall0, busy0 = ticks()
    result = measure()
    wall1, busy1 = ticks()
    return result, (busy1 - busy0) * 1e-9 / (wall1 - wall0)


@pytest.mark.parametrize("rate", [1.0, 10.0])
def test_clock_rate(processes, recorder, robot, rate: float) -> None:
    keys = Keys(robot)
    sim = start_sim(processes, recorder, keys, "--map", "small", "--rate", str(rate))
    wait_until(lambda: recorder.last(keys.clock).stamp > 0.5 * rate, 10.0,
               what="past the start-up transient")
    measured, busy = busy_fraction(sim.pid, lambda: measure_rate(recorder, keys, 2.0))
    # The pacer never runs ahead of the rate. It keeps the rate, or it falls behind only
    # because its thread could not get enough of a core (another load on the machine: it
    # ran or waited for a core nearly all the time); a simulator that ignored the rate
    # would be neither on time nor busy.
    assert measured < 1.05 * rate, measured
    assert measured > 0.9 * rate or busy > 0.8, (measured, busy)
    clocks = [m for _, m in recorder.all(keys.clock)]
    stamps = [c.stamp for c in clocks]
    assert stamps == sorted(stamps)
    assert clocks[-1].rate == pytest.approx(measured, rel=0.25)  # it reports what it does


def test_sensors_motors_and_bad_payloads(processes, recorder, client, robot) -> None:
    keys = Keys(robot)
    start_sim(processes, recorder, keys, "--map", "small", "--pose", "1.5", "1.5", "0",
              "--rate", "2", "--laser-beams", "90", "--laser-fov", "270")
    scan = wait_until(lambda: recorder.last(keys.laser), 10.0, what="a robot_messages.LaserScan")
    assert scan.count == 90 and scan.ranges_array().shape == (90,)
    assert scan.range_max == 8.0 and abs(scan.angle_min + 2.356) < 0.01
    pose = wait_until(lambda: recorder.last(keys.pose), 5.0, what="a robot_messages.Pose")
    assert abs(pose.x - 1.5) < 1e-6 and abs(pose.y - 1.5) < 1e-6
    # Garbage on the motor key never moves the robot (nor feeds the watchdog), while the
    # world goes on: poses of a later sim time (a stalled simulator would pass otherwise).
    for _ in range(20):
        client.put(keys.motors, b"\x93garbage")
        client.put(keys.motors, protocol.MotorCommand(v=1.0, w=0.0).encode()[:-2])
        time.sleep(0.02)
    after_garbage = recorder.last(keys.clock).stamp
    later = wait_until(lambda: (p := recorder.last(keys.pose)).stamp > after_garbage + 0.3
                       and p, 10.0, what="poses 0.3 s of sim time after the garbage")
    assert abs(later.x - 1.5) < 1e-3 and abs(later.v) < 1e-6
    # Valid commands that echo the scan seq: the robot moves and latency is measured.
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:
        latest = recorder.last(keys.laser)
        client.put(keys.motors, protocol.MotorCommand(v=0.5, w=0.0, source="tester", seq=latest.seq,
                                             stamp=latest.stamp).encode())
        time.sleep(0.05)
    moved = recorder.last(keys.pose)
    assert moved.x > 1.8 and moved.controller == "tester"
    stats = wait_until(lambda: (s := recorder.last(keys.sim_stats)) and
                       s.command_latency_samples > 0 and s, 5.0, what="latency SimStats")
    assert 0.0 < stats.command_latency_p50_ms <= stats.command_latency_p99_ms < 1000.0
    # Watchdog: commands stop → after watchdog_s of sim time the robot brakes to a stop at
    # robot.brake (the positive control: it was moving).
    moving = recorder.last(keys.pose)
    assert moving.v > 0.4, moving
    sim = load_all()["simulator"]
    braked = moving.stamp + sim["watchdog_s"] + moving.v / RobotSpec.from_section(
        load_all()[ROBOT_NODE]).brake + 2 * sim["dt"]
    stopped = wait_until(lambda: (p := recorder.last(keys.pose)).stamp > braked and p, 10.0,
                         what="a pose after the watchdog's stop")
    assert abs(stopped.v) < 1e-6, stopped


def test_map_and_control_queryables(processes, recorder, client, robot) -> None:
    keys = Keys(robot)
    process = start_sim(processes, recorder, keys, "--map", "small", "--rate", "5")
    grid = robot_messages.OccupancyGrid.decode(query(client, keys.map))
    assert grid.version == 1
    small = load_map("small")
    assert (OccupancyMap.from_message(grid).occupied == small.occupied).all()
    bad = SimReply.decode(query(client, keys.sim_control,
                                SimReset(map="small", pose=[3.0, 5.5, 0.0]).encode()))
    assert not bad.ok and "inside a wall" in bad.error and bad.run == 0
    garbage = SimReply.decode(query(client, keys.sim_control, b"\x01\x02"))
    assert not garbage.ok and "bad SimReset" in garbage.error
    reset = SimReset(map="office", pose=[2.0, 12.25, 0.0], intruder=[8.0, 12.25, 3.14])
    good = SimReply.decode(query(client, keys.sim_control, reset.encode()))
    assert good.ok and good.run == 1 and good.map_version == 2
    wait_until(lambda: (c := recorder.last(keys.clock)) and c.run == 1, 5.0, what="run 1")
    grid = robot_messages.OccupancyGrid.decode(query(client, keys.map))
    assert grid.version == 2 and grid.width == 800
    # The teleoperated intruder drives from its own key.
    wait_until(lambda: recorder.last(keys.intruder_pose), 5.0, what="intruder pose")
    for _ in range(10):
        forward = protocol.MotorCommand(v=0.8, w=0.0, source="teleop")
        client.put(keys.intruder_motors, forward.encode())
        time.sleep(0.03)
    intruder = recorder.last(keys.intruder_pose)
    assert intruder.x < 7.9 and intruder.controller == "teleop"
    assert abs(recorder.last(keys.pose).x - 2.0) < 1e-3
    # Backing into the west wall (face at x = 0.2) is published as a collision.
    deadline = time.monotonic() + 5.0
    while not recorder.all(keys.collision) and time.monotonic() < deadline:
        client.put(keys.motors, protocol.MotorCommand(v=-1.0, w=0.0).encode())
        time.sleep(0.03)
    collision = wait_until(lambda: recorder.last(keys.collision), 1.0,
                           what="a robot_messages.Collision")
    assert collision.other == "wall" and collision.count == 1 and abs(collision.x - 0.2) < 0.05
    assert processes.stop(process) == 0
    assert "run 1: map office" in processes.log("sim")
