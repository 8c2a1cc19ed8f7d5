"""No single message kills a process: the attacks of issue 8 against real processes over a
real router. Each one used to kill its target (an OverflowError in the period grid, a
division by zero, an infinite cell index, a dead watcher thread); now the target refuses the
value with one clear line and keeps working."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
from pathlib import Path

import msgpack
import pytest
import zenoh

from harness.observer import Observer
from jde_runtime.protocol import Clock, Keys
from jde_runtime.zenoh_session import ZenohSettings
from services.client import query_one
from services.up import Watcher
from simulator.protocol import SimReply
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
    processes.start("parent", "jde_runtime.cli", "parent", "--class", f"{TOYS}:ToyParent",
                    *sim_clock, "--param", "children=a", "--param", "priority=a")
    processes.start("a", "jde_runtime.cli", "a", "--class", f"{TOYS}:ToyChild", *sim_clock,
                    "--param", f"ready_file={ready}", "--param", "v=0.5")
    processes.start("seer", "jde_runtime.cli", "seer", "--class", f"{TOYS}:ToyPerception",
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


@pytest.mark.parametrize("args, words", [
    (["vff", "--param", "period=0"], ["'period' = 0.0", "[0.01, 10] s"]),
    (["follow-gradient", "--param", "vicinity=4"], ["'vicinity' = 4", "one of 3, 5 cells"]),
    (["vff", "--param", "v_max=.inf"], ["'v_max' must be a finite number"]),
    (["toy", "--class", f"{TOYS}:ToyPerception", "--param", "period=0"],
     ["'period' = 0", "[0.001, 3600] s"]),
])
def test_a_param_outside_its_range_is_one_line_and_exit_2(args, words):
    result = subprocess.run([sys.executable, "-m", "jde_runtime.cli", *args],
                            cwd=REPO, capture_output=True, text=True, timeout=60,
                            env=dict(os.environ, PYTHONPATH=str(REPO)))
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1, result.stderr
    assert all(word in lines[0] for word in words), lines[0]


def test_the_simulator_refuses_an_absurd_reset_and_keeps_running(processes, client, robot):
    keys = Keys(robot)
    sim = processes.start("sim", "simulator.service", "--map", "small", "--rate", "1")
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
        [sys.executable, "-m", "services.up", "up", "--map", "small", "--goal", "500", "500",
         "--once"], cwd=tmp_path, capture_output=True, text=True, timeout=60,
        env=dict(os.environ, PYTHONPATH=str(REPO)))
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1, result.stderr
    assert "goal (500, 500) is outside the map 'small'" in lines[0]
    assert "started" not in result.stdout  # nothing was started


def test_a_failing_watcher_ends_jde_up_once(router_endpoint, robot, monkeypatch):
    """The goal checked again against the map the simulator serves (e.g. --no-sim): a failure
    there ends --once with the reason, instead of a dead thread and a stack that never
    stops."""
    def refuse(self, session):  # noqa: ANN001, ANN202
        raise ValueError("goal (500, 500) is outside the map 'office'")

    monkeypatch.setattr(Watcher, "_watch", refuse)
    said: list[str] = []
    supervisor = argparse.Namespace(say=said.append)
    stop = threading.Event()
    watcher = Watcher(argparse.Namespace(once=True), ZenohSettings(
        router=router_endpoint, robot=robot), supervisor, stop)  # type: ignore[arg-type]
    watcher.start()
    watcher.join(30.0)
    assert not watcher.is_alive() and stop.is_set()
    assert watcher.outcome == "failed"
    assert watcher.error == "goal (500, 500) is outside the map 'office'"
    assert said == ["error: goal (500, 500) is outside the map 'office'"]
