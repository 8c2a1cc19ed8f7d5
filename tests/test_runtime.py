"""The runtime with toy schemas, each in its own process, over a real Zenoh router."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest

from harness.observer import Observer
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import SchemaDescription
from robot_interface.messages import LaserScan, Pose
from tests.conftest import Processes, wait_until
from tests.proc_threads import NICE, POLICY, RT_PRIORITY, realtime_granted, thread_stats

TOYS = "harness.toy_schemas"
PERIOD = "period=0.05"


def start_runtime(processes: Processes) -> None:
    processes.start("runtime", "jde_runtime.transport.runtime_service", "--external-router")


def start_child(processes: Processes, name: str, ready_file: Path, v: float,
                *extra: str) -> None:
    processes.start(name, "jde_runtime.transport.schema_cli", name, "--class", f"{TOYS}:ToyChild",
                    "--clock", "wall", "--param", PERIOD, "--param", f"ready_file={ready_file}",
                    "--param", f"v={v}", *extra)


def start_parent(processes: Processes, name: str, children: str, priority: str,
                 ready_file: Path | None = None) -> None:
    extra = ["--param", f"ready_file={ready_file}"] if ready_file else []
    processes.start(name, "jde_runtime.transport.schema_cli", name, "--class", f"{TOYS}:ToyParent",
                    "--clock", "wall", "--param", PERIOD, "--param", f"children={children}",
                    "--param", f"priority={priority}", *extra)


def wait_state(observer: Observer, name: str, state: str, timeout: float = 5.0) -> None:
    wait_until(lambda: observer.state(name) == state, timeout,
               what=f"{name} {state} (states so far: {observer.states(name)})")


def iterations(observer: Observer, *names: str) -> dict[str, int]:
    """Each schema's iteration count, as the runtime's tree reports it (-1 when absent)."""
    tree = observer.tree()
    counts = {s.name: s.iterations for s in tree.schemas} if tree else {}
    return {name: counts.get(name, -1) for name in names}


def wait_alive(observer: Observer, names: set[str], timeout: float = 15.0) -> None:
    wait_until(lambda: names <= observer.alive_schemas(), timeout,
               what=f"schemas {sorted(names)} known to the runtime")


def test_action_selection_step_by_step(processes, observer, tmp_path):
    ready_a, ready_b = tmp_path / "a.ready", tmp_path / "b.ready"
    start_runtime(processes)
    start_parent(processes, "parent", "a,b", "a,b")
    start_child(processes, "a", ready_a, 1.0)
    start_child(processes, "b", ready_b, 2.0)
    wait_alive(observer, {"parent", "a", "b"})

    # Woken by the operator, the parent's preconditions hold: CHECKING → READY → ACTIVE,
    # and it wakes both children, whose preconditions do not hold yet.
    observer.request("parent", "wake")
    wait_state(observer, "parent", "ACTIVE")
    assert observer.states("parent") == ["SLEPT", "CHECKING", "READY", "ACTIVE"]
    wait_state(observer, "a", "CHECKING")
    wait_state(observer, "b", "CHECKING")
    # Not READY while their preconditions fail, however often they evaluate them: count
    # iterations (the runtime's own), not wall time.
    mark = observer.mark()
    counted = iterations(observer, "a", "b")
    wait_until(lambda: all(n >= counted[k] + 5 for k, n in iterations(observer, "a", "b").items()),
               5.0, what="five more iterations of a and b")
    assert observer.state("a") == observer.state("b") == "CHECKING"
    assert not [e for e in observer.since(mark) if e.kind == "state" and e.name in ("a", "b")]

    # One READY sibling: it becomes ACTIVE and only its commands reach the motors.
    ready_b.touch()
    wait_state(observer, "b", "ACTIVE")
    assert observer.states("b") == ["SLEPT", "CHECKING", "READY", "ACTIVE"]

    # Two READY siblings: the parent's priority (a before b) decides.
    ready_a.touch()
    wait_state(observer, "a", "ACTIVE")
    assert observer.states("a") == ["SLEPT", "CHECKING", "READY", "ACTIVE"]
    wait_state(observer, "b", "READY")

    # a's preconditions turn false: it drops out and b takes over.
    ready_a.unlink()
    wait_state(observer, "b", "ACTIVE")
    wait_state(observer, "a", "CHECKING")
    assert observer.states("b")[-3:] == ["ACTIVE", "READY", "ACTIVE"]

    # Parent asleep → whole subtree asleep, and the motors are told to stop.
    mark = observer.mark()
    observer.request("parent", "sleep")
    for name in ("parent", "a", "b"):
        wait_state(observer, name, "SLEPT")
    wait_until(lambda: any(e.kind == "motors" and e.name == "runtime" and e.value == 0.0
                           for e in observer.since(mark)), 2.0, what="zero velocity")


@pytest.mark.parametrize("rogue", [False, True], ids=["polite", "rogue"])
def test_only_the_winner_reaches_the_motors(processes, observer, tmp_path, rogue):
    """Both siblings try to command all the time; across handovers only the ACTIVE one's
    commands arrive. The rogue variant bypasses the framework's check: the runtime gate
    alone must keep it out."""
    ready_a, ready_b = tmp_path / "a.ready", tmp_path / "b.ready"
    ready_b.touch()
    start_runtime(processes)
    start_parent(processes, "parent", "a,b", "a,b")
    rogue_param = ["--param", "rogue=true"] if rogue else []
    start_child(processes, "a", ready_a, 1.0, *rogue_param)
    start_child(processes, "b", ready_b, 2.0, *rogue_param)
    wait_alive(observer, {"parent", "a", "b"})
    observer.request("parent", "wake")
    wait_state(observer, "b", "ACTIVE")
    for _ in range(3):  # handovers b → a → b, three times
        ready_a.touch()
        wait_state(observer, "a", "ACTIVE")
        time.sleep(0.3)
        ready_a.unlink()
        wait_state(observer, "b", "ACTIVE")
        time.sleep(0.3)

    owner = None
    seen = {"a": 0, "b": 0}
    for event in observer.snapshot():
        if event.kind == "state" and event.name in ("a", "b", "parent"):
            if event.value == "ACTIVE" and event.name != "parent":
                owner = event.name
            elif event.name == owner:
                owner = None
        elif event.kind == "motors" and event.name != "runtime":
            assert event.name == owner, f"{event.name} reached the motors while {owner} owned them"
            assert event.value == {"a": 1.0, "b": 2.0}[event.name]
            seen[event.name] += 1
    assert seen["a"] > 5 and seen["b"] > 5, seen


def test_killed_schema_is_detected_and_can_be_woken_again(processes, observer, tmp_path):
    ready_mid, ready_leaf = tmp_path / "mid.ready", tmp_path / "leaf.ready"
    ready_mid.touch()
    ready_leaf.touch()
    start_runtime(processes)
    start_parent(processes, "top", "mid", "mid")
    start_parent(processes, "mid", "leaf", "leaf", ready_file=ready_mid)
    start_child(processes, "leaf", ready_leaf, 1.0)
    wait_alive(observer, {"top", "mid", "leaf"})
    observer.request("top", "wake")
    wait_state(observer, "leaf", "ACTIVE")

    mid = next(p for label, p in processes.started if label == "mid")
    os.kill(mid.pid, signal.SIGKILL)
    # Bounded: the liveliness token of a SIGKILLed process goes within milliseconds.
    wait_state(observer, "mid", "SLEPT", timeout=2.0)
    detected = next(e for e in reversed(observer.snapshot())
                    if e.kind == "state" and e.name == "mid" and e.value == "SLEPT")
    assert detected.reason == "dead"
    wait_state(observer, "leaf", "SLEPT", timeout=1.0)
    tree = observer.tree()
    assert {s.name: s.alive for s in tree.schemas}["mid"] is False

    # Restarted, it is SLEPT; its parent wakes it again and it wakes its own child.
    mid.wait(5)
    start_parent(processes, "mid", "leaf", "leaf", ready_file=ready_mid)
    wait_state(observer, "mid", "ACTIVE", timeout=15.0)
    wait_state(observer, "leaf", "ACTIVE")


def test_perceptive_schema_is_only_slept_or_active(processes, observer, tmp_path):
    start_runtime(processes)
    processes.start("seer", "jde_runtime.transport.schema_cli", "seer", "--class",
                    f"{TOYS}:ToyPerception",
                    "--clock", "wall", "--param", PERIOD)
    wait_alive(observer, {"seer"})
    observer.request("seer", "wake")
    wait_state(observer, "seer", "ACTIVE")
    wait_until(lambda: next(s for s in observer.tree().schemas if s.name == "seer").iterations
               >= 3, 5.0, what="perceptive iterations")
    observer.request("seer", "sleep")
    wait_state(observer, "seer", "SLEPT")
    assert observer.states("seer") == ["SLEPT", "ACTIVE", "SLEPT"]


def test_a_schema_iterates_on_the_arrival_of_its_input(processes, observer, client, robot):
    """Over Zenoh, outside lockstep: each scan makes one iteration as it arrives, long before
    the schema's period (60 s) would; poses, subscribed without it, make none."""
    keys = Keys(robot)
    start_runtime(processes)
    processes.start("seer", "jde_runtime.transport.schema_cli", "seer", "--class",
                    f"{TOYS}:ArrivalPerception", "--clock", "wall", "--param", "period=60")
    wait_alive(observer, {"seer"})
    observer.request("seer", "wake")
    wait_state(observer, "seer", "ACTIVE")
    wait_until(lambda: iterations(observer, "seer")["seer"] == 1, 5.0,
               what="the first iteration, at the wake")
    for n in range(3):
        client.put(keys.pose, Pose(stamp=time.time(), x=1.0, y=2.0, theta=0.0, v=0.0,
                                   w=0.0).encode())
        client.put(keys.laser, LaserScan(stamp=time.time(), seq=n + 1, angle_min=-1.0,
                                         angle_increment=1.0, range_max=4.0, count=3,
                                         ranges=bytes(12), x=1.0, y=2.0, theta=0.0).encode())
        wait_until(lambda n=n: iterations(observer, "seer")["seer"] >= n + 2, 20.0,
                   what=f"the iteration of scan {n + 1}")
    assert iterations(observer, "seer")["seer"] == 4  # one per scan, none per pose


def thread_niceness(pid: int) -> list[int]:
    """The niceness of every thread of ``pid``."""
    return [int(fields[NICE]) for fields in thread_stats(pid)]


def test_a_schema_started_with_nice_yields_in_every_thread(processes, observer):
    start_runtime(processes)
    seer = processes.start("seer", "jde_runtime.transport.schema_cli", "seer", "--class",
                           f"{TOYS}:ToyPerception", "--clock", "wall", "--param", PERIOD,
                           "--param", "nice=7")
    plain = processes.start("plain", "jde_runtime.transport.schema_cli", "plain", "--class",
                            f"{TOYS}:ToyPerception", "--clock", "wall", "--param", PERIOD)
    wait_alive(observer, {"seer", "plain"})
    # Zenoh's threads exist once the schema is known: they inherited the main thread's.
    assert len(thread_niceness(seer.pid)) > 1
    assert set(thread_niceness(seer.pid)) == {os.nice(0) + 7}
    assert set(thread_niceness(plain.pid)) == {os.nice(0)}


def thread_scheduling(pid: int) -> set[tuple[int, int]]:
    """(real-time priority, policy) of every thread of ``pid``."""
    return {(int(fields[RT_PRIORITY]), int(fields[POLICY])) for fields in thread_stats(pid)}


def test_a_driver_takes_its_realtime_priority_only_while_active(processes, observer,
                                                                tmp_path):
    """At a laser instant every process wakes on two cores; the driver in control preempts
    them while it is ACTIVE, and only then. Without the privilege it says so and drives at the
    normal priority."""
    granted = realtime_granted()
    ready_a, ready_b = tmp_path / "a.ready", tmp_path / "b.ready"
    ready_b.touch()
    runtime = processes.start("runtime", "jde_runtime.transport.runtime_service",
                              "--external-router")
    start_parent(processes, "parent", "a,b", "a,b")
    a = processes.start("a", "jde_runtime.transport.schema_cli", "a", "--class",
                        f"{TOYS}:ToyChild", "--clock",
                        "wall", "--param", PERIOD, "--param", f"ready_file={ready_a}",
                        "--param", "v=1.0", "--param", "realtime_priority=7")
    start_child(processes, "b", ready_b, 2.0)
    wait_alive(observer, {"parent", "a", "b"})
    normal = {(0, os.SCHED_OTHER)}
    assert thread_scheduling(runtime.pid) == ({(10, os.SCHED_FIFO)} if granted else normal)
    observer.request("parent", "wake")
    wait_state(observer, "b", "ACTIVE")
    assert thread_scheduling(a.pid) == normal  # CHECKING: no priority
    ready_a.touch()
    wait_state(observer, "a", "ACTIVE")
    held = {(7, os.SCHED_FIFO)} if granted else normal
    wait_until(lambda: thread_scheduling(a.pid) == held, 2.0,
               what=f"a's threads at {held} (now {thread_scheduling(a.pid)})")
    ready_a.unlink()
    wait_state(observer, "b", "ACTIVE")
    wait_state(observer, "a", "CHECKING")
    wait_until(lambda: thread_scheduling(a.pid) == normal, 2.0,
               what=f"a's threads back to normal (now {thread_scheduling(a.pid)})")
    if not granted:
        assert "real-time priority 7 refused" in processes.log("a")


def test_a_driver_hung_at_its_realtime_priority_goes_stale_and_the_motors_are_held(
        processes, observer, tmp_path):
    """A driver's busy loop at SCHED_FIFO neither freezes the machine nor keeps the motors:
    the runtime (at its own real-time priority) finds it silent and stops the robot."""
    ready_a, ready_b = tmp_path / "a.ready", tmp_path / "b.ready"
    ready_b.touch()
    start_runtime(processes)
    start_parent(processes, "parent", "a,b", "a,b")
    hung = processes.start("a", "jde_runtime.transport.schema_cli", "a", "--class",
                           f"{TOYS}:HungChild",
                           "--clock", "wall", "--param", PERIOD, "--param",
                           f"ready_file={ready_a}", "--param", "realtime_priority=10")
    start_child(processes, "b", ready_b, 2.0)
    wait_alive(observer, {"parent", "a", "b"})
    observer.request("parent", "wake")
    wait_state(observer, "b", "ACTIVE")
    mark = observer.mark()
    ready_a.touch()
    wait_state(observer, "a", "ACTIVE")
    wait_until(lambda: {s.name: s.stale for s in observer.tree().schemas}.get("a"), 10.0,
               what="the hung driver STALE")
    wait_until(lambda: any(e.kind == "motors" and e.name == "runtime" and e.value == 0.0
                           for e in observer.since(mark)), 3.0, what="zero velocity")
    # The driver is really hung, spinning at its priority (the positive control: without it
    # a driver that merely died would pass), while the runtime still answers and holds the
    # motors: a real-time busy loop froze neither.
    spent = process_cpu_s(hung.pid)
    wait_until(lambda: process_cpu_s(hung.pid) > spent + 0.3, 10.0, what="a still spinning")
    if realtime_granted():
        assert (10, os.SCHED_FIFO) in thread_scheduling(hung.pid)
    tree = observer.tree()
    assert tree is not None and tree.motor_owner != "a"
    assert {s.name: s.stale for s in tree.schemas}["a"]


def process_cpu_s(pid: int) -> float:
    """User + system CPU seconds of ``pid`` so far (fields 14 and 15 of its stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def test_a_parent_is_asked_once_per_situation_until_it_is_modulated(processes, observer,
                                                                    tmp_path):
    """Two READY siblings report every 50 ms; the parent's choice is a function of the
    situation and of its parameters (Schema.arbitrate's contract), so the runtime asks it
    once, not at every report, and asks again once the parent's parameters change."""
    asked = tmp_path / "arbitrations.log"
    ready_a, ready_b = tmp_path / "a.ready", tmp_path / "b.ready"
    ready_a.touch()
    ready_b.touch()
    start_runtime(processes)
    processes.start("parent", "jde_runtime.transport.schema_cli", "parent", "--class",
                    f"{TOYS}:ToyParent",
                    "--clock", "wall", "--param", PERIOD, "--param", "children=a,b",
                    "--param", "priority=a,b", "--param", f"arbitration_log={asked}")
    start_child(processes, "a", ready_a, 1.0)
    start_child(processes, "b", ready_b, 2.0)
    wait_alive(observer, {"parent", "a", "b"})
    observer.request("parent", "wake")
    wait_state(observer, "a", "ACTIVE")
    wait_state(observer, "b", "READY")

    def reports() -> int:
        tree = observer.tree()
        return sum(s.iterations for s in tree.schemas if s.name in ("a", "b")) if tree else 0

    def asked_lines() -> list[str]:
        return asked.read_text().splitlines() if asked.exists() else []

    # b's READY is published before the runtime asks the parent about the new situation.
    wait_until(lambda: "a,b|a,b" in asked_lines(), 5.0, what="the parent asked about a and b")
    before, reported = len(asked_lines()), reports()
    wait_until(lambda: reports() >= reported + 40, 10.0, what="40 more reports of a and b")
    assert len(asked_lines()) == before, asked_lines()[before:]

    observer.request("parent", "modulate", priority="b,a")
    wait_state(observer, "b", "ACTIVE")
    assert asked_lines()[before:] == ["a,b|a,b"]
    assert observer.states("a")[-2:] == ["ACTIVE", "READY"]


def test_a_schema_that_describes_itself_late_is_still_adopted(processes, observer, client,
                                                              robot):
    """A schema on a loaded machine holds its liveliness token but answers describe seconds
    late (past the quick attempts): the runtime keeps asking, less and less often, and takes
    it in once it answers, instead of leaving it out for good."""
    keys = Keys(robot)
    start_runtime(processes)
    wait_until(lambda: observer.tree() is not None, 15.0, what="the runtime's tree")
    token = client.liveliness().declare_token(keys.schema_alive("late"))
    try:
        wait_until(lambda: "described itself" in processes.log("runtime"), 15.0,
                   what="the runtime to give up its quick attempts")
        assert "late" not in observer.alive_schemas()
        description = SchemaDescription(
            name="late", kind="perceptive", period=0.1, pid=os.getpid(), host="test",
            instance="late-instance", nonce="late-nonce", zid=str(client.zid()),
            started=time.time()).encode()
        answering = client.declare_queryable(
            keys.schema_describe("late"),
            lambda query: query.reply(query.key_expr, description))
        try:
            began = time.monotonic()
            wait_alive(observer, {"late"}, timeout=20.0)
            assert time.monotonic() - began < 5.0  # the first slower attempts come soon
        finally:
            answering.undeclare()
    finally:
        token.undeclare()
    assert "schema late (perceptive" in processes.log("runtime")
