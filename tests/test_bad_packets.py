"""No single message kills a process: the attacks of issue 8 against real processes over a
real router. Each one used to kill its target (an OverflowError in the period grid, a
division by zero, an infinite cell index, a dead watcher thread); now the target refuses the
value with one clear line and keeps working."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

import msgpack
import numpy as np
import pytest
import zenoh

from harness.observer import Observer
from jde_runtime.wire.codec import MalformedMessage
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import ActivationRequest, Clock
from operator_tools.client import query_one
from robot_interface.messages import LaserScan, OccupancyGrid, Pose
from simulator.sim_messages import MoverSpec, SimReply, SimReset
from tests.conftest import REPO, Processes, wait_until
from tests.test_runtime import TOYS, start_runtime, wait_alive, wait_state

CLOCK_STEP_S = 0.02  # s of sim time per published clock (50 Hz, as the simulator)


class FakeSimClock:
    """Publishes the sim clock as the simulator would (one step every 20 ms wall), so the
    schemas iterate on sim time; the attack goes out on the same key."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self._publisher = session.declare_publisher(keys.clock)
        self._stop = threading.Event()
        self.stamp = 0.0
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(CLOCK_STEP_S):
            self.stamp += CLOCK_STEP_S
            self._publisher.put(Clock(stamp=self.stamp).encode())

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self._publisher.undeclare()


def start_sim_schemas(processes: Processes, tmp_path: Path) -> None:
    ready = tmp_path / "ready"
    ready.touch()
    sim_clock = ("--clock", "sim", "--param", "period=0.05")
    processes.start("parent", "jde_runtime.transport.schema_cli", "parent", "--class",
                    f"{TOYS}:ToyParent",
                    *sim_clock, "--param", "children=a", "--param", "priority=a")
    processes.start("a", "jde_runtime.transport.schema_cli", "a", "--class", f"{TOYS}:ToyChild",
                    *sim_clock,
                    "--param", f"ready_file={ready}", "--param", "v=0.5")
    processes.start("seer", "jde_runtime.transport.schema_cli", "seer", "--class",
                    f"{TOYS}:ToyPerception",
                    *sim_clock)


def iterations(observer: Observer) -> dict[str, int]:
    tree = observer.tree()
    return {s.name: s.iterations for s in tree.schemas} if tree else {}


def keeps_iterating(observer: Observer, names: list[str], more: int = 10) -> None:
    before = iterations(observer)
    wait_until(lambda: all(iterations(observer).get(n, 0) >= before.get(n, 0) + more
                           for n in names), 15.0, interval=0.1,
               what=f"{names} iterating again ({before} → {iterations(observer)})")


@pytest.fixture
def awake_sim_schemas(processes, observer, client, robot, tmp_path):
    """A toy hierarchy on a fake sim clock, every schema awake and iterating."""
    clock = FakeSimClock(client, Keys(robot))
    try:
        start_runtime(processes)
        start_sim_schemas(processes, tmp_path)
        wait_alive(observer, {"parent", "a", "seer"})
        observer.request("parent", "wake")
        observer.request("seer", "wake")
        wait_state(observer, "a", "ACTIVE", timeout=10.0)
        wait_state(observer, "seer", "ACTIVE")
        keeps_iterating(observer, ["parent", "a", "seer"], more=5)
        yield clock
    finally:
        clock.close()


def _scan(ranges: list[float], **fields: object) -> dict:
    return {"stamp": 1.0, "seq": 1, "angle_min": -1.5, "angle_increment": 0.1,
            "range_max": 8.0, "count": len(ranges),
            "ranges": np.asarray(ranges, "<f4").tobytes(), **fields}


@pytest.mark.parametrize("message_type, obj, words", [
    (Clock, {"stamp": 1e308}, "Clock.stamp: 1e+308 outside"),
    (Clock, {"stamp": 2 ** 64 - 1}, "Clock.stamp"),
    (LaserScan, _scan([1.0, float("nan")]), "ranges must be finite"),
    (LaserScan, _scan([1.0, -0.5]), "ranges must be finite"),
    (LaserScan, _scan([1.0], count=2), "array of 4 bytes does not match shape (2,)"),
    (Pose, {"stamp": 0.0, "v": 1e5}, "Pose.v: 100000.0 outside"),
    (SimReset, {"pose": [1e308, 0.0, 0.0]}, "SimReset.pose[0]: 1e+308 outside"),
    (MoverSpec, {"path": [[0.0, 1e7]]}, "MoverSpec.path[0][1]"),
    (ActivationRequest, {"requester": "", "target": "a", "action": "modulate",
                         "params": {"period": 1e300}}, "ActivationRequest.params.period"),
    (OccupancyGrid, {"name": "m", "version": 1, "resolution": 0.05, "width": 10000,
                     "height": 10000, "cells": b"\0"}, "1 cells do not match 10000×10000"),
])
def test_the_attack_payloads_are_refused_when_decoded(message_type, obj, words):
    with pytest.raises(MalformedMessage) as error:
        message_type.decode(msgpack.packb(obj, use_bin_type=True))
    assert words in str(error.value)


def test_an_absurd_clock_kills_no_schema(awake_sim_schemas, processes, observer, client,
                                         robot):
    keys = Keys(robot)
    attacks = [Clock(stamp=1e308).encode(),  # the one that killed every awake schema
               msgpack.packb({"stamp": float("inf")}), msgpack.packb({"stamp": float("nan")}),
               msgpack.packb({"stamp": -1e308}), msgpack.packb({"stamp": 2 ** 64 - 1}),
               msgpack.packb({"stamp": 1.0, "rate": 1e308, "run": 2 ** 63}),
               Clock(stamp=1e10).encode()]  # valid but far ahead: the grid must come back
    for payload in attacks:
        client.put(keys.clock, payload, congestion_control=zenoh.CongestionControl.BLOCK)
    keeps_iterating(observer, ["parent", "a", "seer"])
    assert all(process.poll() is None for _, process in processes.started)
    for name in ("parent", "a", "seer"):
        log = processes.log(name)
        assert "Traceback" not in log, log[-2000:]
        assert "dropped invalid message on" in log and "Clock.stamp" in log
    assert {observer.state(name) for name in ("a", "seer")} == {"ACTIVE"}


def test_a_zero_period_modulation_is_refused_once(awake_sim_schemas, processes, observer):
    for value in (0, 0, 0, -1.0, "fast", 1e-9):
        observer.request("parent", "modulate", period=value)
    keeps_iterating(observer, ["parent", "a"])
    log = processes.log("parent")
    refusals = [line for line in log.splitlines() if "ignored modulation period=0" in line]
    assert len(refusals) == 1, refusals  # the same refusal is logged once
    assert "outside its range [0.001, 3600] s" in refusals[0]
    assert "ignored modulation period=-1.0" in log and "ignored modulation period='fast'" in log
    assert "Traceback" not in log
    assert processes.started[1][1].poll() is None


def test_inconsistent_sensor_messages_kill_no_real_schema(processes, observer, client, robot):
    """VFF (laser, pose, field) on sim time, fed scans whose bytes do not match their count, NaN
    or negative ranges, absurd poses and a field whose bytes do not match its shape — among
    valid but extreme ones (an echo at 0 m all round, a pose 1000 km away)."""
    keys = Keys(robot)
    clock = FakeSimClock(client, keys)
    try:
        start_runtime(processes)
        processes.start("vff", "jde_runtime.transport.schema_cli", "vff", "--clock", "sim")
        # The operator wakes only roots: a toy root parent wakes VFF.
        processes.start("boss", "jde_runtime.transport.schema_cli", "boss", "--class",
                        f"{TOYS}:ToyParent",
                        "--clock", "sim", "--param", "children=vff")
        wait_alive(observer, {"vff", "boss"}, timeout=30.0)
        observer.request("boss", "wake")
        wait_until(lambda: observer.state("vff") in ("CHECKING", "READY", "ACTIVE"), 10.0,
                   what="vff awake")
        keeps_iterating(observer, ["vff"], more=3)

        def scan(ranges: np.ndarray, **fields: object) -> bytes:
            return msgpack.packb({
                "stamp": clock.stamp, "seq": 7, "angle_min": -1.5, "angle_increment": 0.1,
                "range_max": 8.0, "count": 31, "ranges": ranges.astype("<f4").tobytes(),
                **fields}, use_bin_type=True)

        bad = [scan(np.ones(30)), scan(np.full(31, np.nan)), scan(np.full(31, -1.0)),
               scan(np.full(31, 9.0)), scan(np.ones(31), x=1e308), scan(np.ones(31), count=0)]
        extreme = [scan(np.zeros(31)), scan(np.ones(31), x=1e6, y=-1e6, theta=1e3)]
        poses = [msgpack.packb({"stamp": 1.0, "x": 1e308}), msgpack.packb(
            {"stamp": 1.0, "theta": float("inf")}), msgpack.packb({"stamp": 1.0,
                                                                   "collisions": 2 ** 64 - 1})]
        field = msgpack.packb({"goal_id": 1, "status": "ok", "width": 10, "height": 10,
                               "field": b"\0\0\0\0", "target": b"\0\0\0\0"},
                              use_bin_type=True)
        for _ in range(3):
            for payload in bad + extreme:
                client.put(keys.laser, payload, congestion_control=zenoh.CongestionControl.BLOCK)
            for payload in poses:
                client.put(keys.pose, payload, congestion_control=zenoh.CongestionControl.BLOCK)
            client.put(keys.stimulus("gradient"), field)
        keeps_iterating(observer, ["vff"])
        assert processes.started[1][1].poll() is None
        log = processes.log("vff")
        assert "Traceback" not in log and "hook of vff failed" not in log, log[-3000:]
        # One line per key every 5 s (the rest is counted): the first refusal of each key.
        for words in ("LaserScan: array of 120 bytes does not match shape (31,)",
                      "Pose.x: 1e+308 outside",
                      "GradientField: field of 4 bytes does not match 10×10"):
            assert words in log, words
    finally:
        clock.close()


@pytest.mark.parametrize("args, words", [
    (["vff", "--param", "period=0"], ["'period' = 0.0", "[0.01, 10] s"]),
    (["follow-gradient", "--param", "vicinity=4"], ["'vicinity' = 4", "one of 3, 5 cells"]),
    (["vff", "--param", "v_max=.inf"], ["'v_max' must be a finite number"]),
    (["toy", "--class", f"{TOYS}:ToyPerception", "--param", "period=0"],
     ["'period' = 0", "[0.001, 3600] s"]),
])
def test_a_param_outside_its_range_is_one_line_and_exit_2(args, words):
    result = subprocess.run([sys.executable, "-m", "jde_runtime.transport.schema_cli", *args],
                            cwd=REPO, capture_output=True, text=True, timeout=60,
                            env=dict(os.environ, PYTHONPATH=str(REPO)))
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1, result.stderr
    assert all(word in lines[0] for word in words), lines[0]


def test_the_simulator_refuses_an_absurd_reset_and_keeps_running(processes, client, robot):
    keys = Keys(robot)
    sim = processes.start("sim", "simulator.sim_service", "--map", "small", "--rate", "1")
    clocks: list[float] = []
    client.declare_subscriber(keys.clock, lambda s: clocks.append(
        Clock.decode(s.payload.to_bytes()).stamp))
    wait_until(lambda: clocks, 30.0, what="the simulator's clock")

    def reset(obj: dict) -> SimReply:
        reply = query_one(client, keys.sim_control, SimReply,
                          payload=_Raw(msgpack.packb(obj)), timeout=10.0)
        assert reply is not None, "the simulator did not answer"
        return reply

    attacks = {  # request → words of the refusal
        "pose 1e308": ({"pose": [1e308, 0.0, 0.0]}, ["pose[0]", "1e+308 outside"]),
        "pose nan": ({"pose": [float("nan"), 1.0, 0.0]}, ["pose[0]", "not a finite"]),
        "intruder": ({"intruder": [0.0, -1e300, 0.0]}, ["intruder[1]", "outside"]),
        "mover path": ({"movers": [{"path": [[1e308, 0.0]]}]}, ["path[0][0]", "outside"]),
        "mover size": ({"movers": [{"size": [1e308], "path": [[1.0, 1.0]]}]}, ["size[0]"]),
        "outside the map": ({"pose": [500.0, 500.0, 0.0]}, ["outside map small"]),
    }
    for name, (request, words) in attacks.items():
        reply = reset(request)
        assert not reply.ok, name
        assert all(word in reply.error for word in words), (name, reply.error)
    assert sim.poll() is None
    good = reset({"map": "small", "pose": [1.5, 1.5, 0.0]})
    assert good.ok and good.run == 1, good
    seen = len(clocks)
    wait_until(lambda: len(clocks) > seen + 10, 10.0, what="the clock after the attacks")
    assert "Traceback" not in processes.log("sim")


class _Raw:
    """A query payload that is already bytes (what a rogue client sends)."""

    def __init__(self, raw: bytes) -> None:
        self.raw = raw

    def encode(self) -> bytes:
        return self.raw


def test_jde_up_refuses_a_goal_outside_the_map_at_once(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "bringup.up", "up", "--map", "small", "--goal", "500", "500",
         "--once"], cwd=tmp_path, capture_output=True, text=True, timeout=60,
        env=dict(os.environ, PYTHONPATH=str(REPO)))
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1, result.stderr
    assert "goal (500, 500) is outside the map 'small'" in lines[0]
    assert "started" not in result.stdout  # nothing was started


@pytest.mark.slow
def test_a_goal_outside_the_served_map_ends_jde_up_once(processes, router_endpoint, robot,
                                                       tmp_path):
    """With --no-sim (the robot is another process) the goal can only be checked against the
    map the robot serves: a goal outside it ends --once with the reason, instead of a dead
    thread and a stack that never stops; a goal inside it is sent and reached (the positive
    control, on the same simulator)."""
    processes.start("sim", "simulator.sim_service", "--map", "small", "--rate", "5")

    def up(*goal: str) -> subprocess.Popen[str]:
        return subprocess.Popen(
            [sys.executable, "-m", "bringup.up", "up", "--no-sim", "--external-router",
             "--router", router_endpoint, "--robot", robot, "--goal",
             *goal, "--once"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True, env=dict(os.environ, PYTHONPATH=str(REPO)), start_new_session=True)

    outside = up("30", "20")  # outside the 10 × 8 m small map
    try:
        out, err = outside.communicate(timeout=120)
    finally:
        outside.kill()
    assert outside.returncode != 0, out + err
    errors = [line for line in out.splitlines() if "error:" in line]
    assert len(errors) == 1 and "goal (30, 20) is outside the map 'small'" in errors[0], out
    assert "navigating to" not in out and "Traceback" not in out + err

    inside = up("8", "4")
    try:
        out, err = inside.communicate(timeout=180)
    finally:
        inside.kill()
    assert "navigating to (8, 4)" in out, out + err
    assert "arrived" in out and inside.returncode == 0, out + err
