"""The in-process closed loop (harness.local): toy hierarchies behave as over Zenoh
(tests/test_runtime.py), and the navigation schemas drive the simulated robot to a goal."""

from __future__ import annotations

import math

import numpy as np

from harness.local import LocalRuntime
from harness.local_stack import navigate
from harness.toy_schemas import ToyChild, ToyParent, ToyPerception
from jde_runtime.core.states import SchemaState
from jde_runtime.wire.runtime_messages import MotorCommand
from simulator.engine import reset_request

A, P = SchemaState.ACTIVE, SchemaState.SLEPT


def toys(tmp_path, **parent):
    ready_a, ready_b = tmp_path / "a.ready", tmp_path / "b.ready"
    specs = [
        ("parent", ToyParent, {"period": 0.05, "children": "a,b", "priority": "a,b",
                               **parent}),
        ("a", ToyChild, {"period": 0.05, "ready_file": str(ready_a), "v": 1.0}),
        ("b", ToyChild, {"period": 0.05, "ready_file": str(ready_b), "v": 0.5}),
    ]
    runtime = LocalRuntime(specs)
    runtime.reset(reset_request("small", (1.5, 1.5, 0.0)))
    return runtime, ready_a, ready_b


def test_action_selection_step_by_step(tmp_path):
    runtime, ready_a, ready_b = toys(tmp_path)
    applied = runtime.record(runtime.keys.pose)
    runtime.request("parent", "wake")
    runtime.run_until(lambda: False, 0.2)
    assert runtime.state("parent") is A
    assert runtime.state("a") is runtime.state("b") is SchemaState.CHECKING
    assert runtime.hierarchy.motor_owner() == "parent"

    ready_b.touch()  # one READY sibling: ACTIVE, and only its commands reach the motors
    runtime.run_until(lambda: False, 0.3)
    assert runtime.state("b") is A and runtime.hierarchy.motor_owner() == "b"
    assert applied[-1].controller == "b"

    ready_a.touch()  # two READY: the parent's priority decides
    runtime.run_until(lambda: False, 0.2)
    assert runtime.state("a") is A and runtime.state("b") is SchemaState.READY
    runtime.run_until(lambda: False, 0.5)
    assert applied[-1].controller == "a" and applied[-1].v > 0.6  # a drives at 1 m/s

    ready_a.unlink()  # a drops out, b takes over
    runtime.run_until(lambda: False, 0.2)
    assert runtime.state("b") is A and runtime.state("a") is SchemaState.CHECKING

    runtime.request("parent", "sleep")  # the subtree sleeps and the robot stops
    runtime.run_until(lambda: False, 1.0)
    assert {runtime.state(n) for n in ("parent", "a", "b")} == {P}
    assert runtime.hierarchy.motor_owner() is None
    assert abs(applied[-1].v) < 1e-6


def test_parent_losing_its_preconditions_sleeps_its_subtree(tmp_path):
    parent_ready = tmp_path / "parent.ready"
    parent_ready.touch()
    runtime, _, ready_b = toys(tmp_path, ready_file=str(parent_ready))
    ready_b.touch()
    runtime.request("parent", "wake")
    runtime.run_until(lambda: runtime.state("b") is A, 1.0)
    parent_ready.unlink()
    runtime.run_until(lambda: runtime.state("parent") is SchemaState.CHECKING, 1.0)
    assert runtime.state("a") is runtime.state("b") is P


def test_only_the_motor_owner_reaches_the_simulation(tmp_path):
    runtime, _, _ = toys(tmp_path)
    runtime.request("parent", "wake")
    runtime.run_until(lambda: False, 0.2)
    # A command from a CHECKING child is refused by its context …
    assert not runtime.hosted["a"].command_motors(1.0, 0.0)
    # … and one that bypasses it is stopped by the gate.
    runtime.motors("a", MotorCommand(v=1.0, w=0.0, source="a"))
    runtime.run_until(lambda: False, 0.5)
    assert abs(runtime.sim.world.robot.v) < 1e-6


def test_a_perceptive_schema_is_active_once_woken():
    runtime = LocalRuntime([("eyes", ToyPerception, {"period": 0.1})])
    runtime.reset(reset_request("small", (1.5, 1.5, 0.0)))
    runtime.request("eyes", "wake")
    runtime.run_until(lambda: False, 0.35)
    assert runtime.state("eyes") is A
    assert runtime.hosted["eyes"].iterations == 4  # at 0, 0.1, 0.2, 0.3 s of sim time


def test_navigation_arrives_on_the_small_map(tmp_path):
    runtime = LocalRuntime.registered(traces=tmp_path)
    run = navigate(runtime, "small", (1.5, 1.5, 0.0), (8.0, 4.0), timeout_s=60.0)
    assert (run.status.phase, run.status.reason) == ("arrived", ""), run.status
    last = run.poses[-1]
    assert math.hypot(last.x - 8.0, last.y - 4.0) < 0.6
    assert not run.collisions and run.min_clearance() > 0.0
    assert "follow-gradient" in run.owners
    assert run.trace is not None and run.trace.phase == "arrived"
    assert list(tmp_path.glob(f"*-goal{run.goal_id}.npz"))
    # Deterministic: the same run again gives the same path.
    again = navigate(runtime, "small", (1.5, 1.5, 0.0), (8.0, 4.0), timeout_s=60.0)
    assert again.xy.shape == run.xy.shape
    np.testing.assert_allclose(again.xy, run.xy)
