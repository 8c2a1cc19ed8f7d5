"""The one schema lifecycle (jde_runtime.core.lifecycle): the order of the user's hooks, the period
grid, the gate and guarded hooks, step by step. Every host (Zenoh, in-process, these fakes)
runs this same code."""

from __future__ import annotations

from typing import Any

from jde_runtime.config.params import node_params
from jde_runtime.core.schema import Schema
from jde_runtime.core.states import SchemaKind, SchemaState
from schemas.follow_gradient import FollowGradient
from schemas.vff import VFF
from tests.schema_fakes import FakeContext, make_schema

ACTIVE, CHECKING, READY, SLEPT = (SchemaState.ACTIVE, SchemaState.CHECKING, SchemaState.READY,
                                  SchemaState.SLEPT)


class Recorder(Schema):
    """Writes every hook call into ``calls``."""

    calls: list[str]

    def setup(self) -> None:
        self.calls = ["setup"]

    def on_wake(self) -> None:
        self.calls.append("on_wake")

    def on_sleep(self) -> None:
        self.calls.append("on_sleep")

    def on_state(self, old: SchemaState, new: SchemaState) -> None:
        self.calls.append(f"on_state {old.value}->{new.value}")

    def on_modulate(self, changed: dict[str, Any]) -> None:
        self.calls.append(f"on_modulate {sorted(changed)}")

    def preconditions(self) -> bool:
        self.calls.append("preconditions")
        return bool(self.params["ready"])

    def iterate(self) -> None:
        self.calls.append(f"iterate (motors sent: {self.ctx.command_motors(0.5, 0.0)})")


class Perceiver(Recorder):
    kind = SchemaKind.PERCEPTIVE


def hosted(cls: type[Schema] = Recorder, **params: Any) -> FakeContext:
    ctx = FakeContext(cls, "rec", {"period": 0.1, "ready": False, "gain": 1.0, **params})
    ctx.setup()
    return ctx


def test_the_hooks_run_in_the_framework_order():
    ctx = hosted()
    ctx.command(CHECKING, {"gain": 2.0})  # a wake with a modulation
    ctx.tick(0.0)
    ctx.command(ACTIVE, {})
    ctx.tick(0.1)
    ctx.command(SLEPT, {})
    assert ctx.schema.calls == [
        "setup",
        "on_modulate ['gain']", "on_wake", "on_state SLEPT->CHECKING",
        "preconditions", "iterate (motors sent: False)",  # CHECKING: the gate drops it
        "on_state CHECKING->ACTIVE",
        "preconditions", "iterate (motors sent: True)",
        "on_state ACTIVE->SLEPT", "on_sleep",
    ]
    assert [(r.iteration, r.stamp, r.state) for r in ctx.reports] == [
        (1, 0.0, "CHECKING"), (2, 0.1, "ACTIVE")]
    assert ctx.motors == [(0.5, 0.0, 0.0, 0)]


def test_a_slept_schema_never_iterates_and_its_requests_are_dropped():
    ctx = hosted()
    assert not ctx.tick(0.0)
    assert not ctx.wake("child") and not ctx.command_motors(1.0, 0.0)
    assert ctx.requests == [] and ctx.motors == [] and ctx.reports == []


def test_iterations_fall_on_the_period_grid():
    ctx = hosted()
    ctx.command(ACTIVE, {})
    ticks = [t for t in (0.03, 0.05, 0.1, 0.13, 0.2, 0.25, 0.31, 0.399, 0.4)
             if ctx.tick(t)]
    # The first at once after waking, then at multiples of 0.1 s (a late tick counts once).
    assert ticks == [0.03, 0.1, 0.2, 0.31, 0.4]
    ctx.restart_period_grid()  # time jumped back (a new simulation)
    assert ctx.tick(0.01)


def test_an_input_iterated_on_arrival_makes_the_iteration_as_it_comes():
    ctx = hosted(ready=True)
    assert not ctx.arrived(0.0)  # asleep: an arrival makes no iteration
    ctx.command(ACTIVE, {})
    assert ctx.tick(0.0)  # the first at once after waking, on the grid
    # Scans at phase 0.04 of the 0.1 s grid, a little early or late: one iteration each, as
    # it arrives; the grid instants in between make none.
    events = [("arrival", 0.04), ("tick", 0.1), ("arrival", 0.145), ("tick", 0.2),
              ("arrival", 0.238), ("tick", 0.3), ("tick", 0.35)]
    done = [(kind, t) for kind, t in events
            if (ctx.arrived(t) if kind == "arrival" else ctx.tick(t))]
    assert done == [("arrival", 0.04), ("arrival", 0.145), ("arrival", 0.238)]
    # The scans stop: the periodic iteration comes 1.5 periods after the last (a late tick),
    # then on the grid again.
    later = [t for t in (0.38, 0.39, 0.395, 0.4, 0.45, 0.5, 0.6) if ctx.tick(t)]
    assert later == [0.39, 0.4, 0.5, 0.6]
    assert [r.stamp for r in ctx.reports] == [0.0, 0.04, 0.145, 0.238, 0.39, 0.4, 0.5, 0.6]
    assert len(ctx.motors) == 8  # every one of them commanded (ACTIVE, preconditions hold)
    ctx.command(SLEPT, {})
    assert not ctx.arrived(0.64) and len(ctx.reports) == 8
    ctx.command(CHECKING, {})
    ctx.suspend()  # the runtime is lost: nothing runs, arrivals included
    assert not ctx.arrived(0.7) and len(ctx.reports) == 8


def test_data_stamped_on_the_grid_wait_for_the_clock_of_their_instant():
    """A simulator's scans are stamped at the grid instants and published right before that
    instant's clock: the periodic iteration takes them, as without iterate_on_arrival."""
    ctx = hosted(ready=True)
    ctx.command(ACTIVE, {})
    assert not ctx.arrived(0.0, stamp=0.0)  # just woken: the tick iterates at once
    assert ctx.tick(0.0)
    events = [("arrival", 0.08, 0.1), ("tick", 0.1, None), ("arrival", 0.18, 0.2),
              ("tick", 0.2, None), ("arrival", 0.25, 0.25), ("tick", 0.3, None),
              ("arrival", 0.33, None)]
    done = [(kind, t) for kind, t, stamp in events
            if (ctx.arrived(t, stamp) if kind == "arrival" else ctx.tick(t))]
    # On the grid: the ticks; off it (0.25) or unstamped: at once, the next tick postponed.
    assert done == [("tick", 0.1), ("tick", 0.2), ("arrival", 0.25), ("arrival", 0.33)]


def test_after_a_late_iteration_the_grid_data_wait_for_their_clock_again():
    """The schema's thread was late (descheduled past an instant): the overdue periodic
    iteration is the tick's, at once, so the simulator's next scans are awaited on the grid
    again instead of each making an iteration on arrival from then on."""
    ctx = hosted(ready=True)
    ctx.command(ACTIVE, {})
    assert ctx.tick(0.0) and ctx.tick(0.1)
    # Stalled past 0.2: scan 0.3 arrives (before clock 0.3) with the iteration of 0.2 overdue.
    assert not ctx.arrived(0.28, stamp=0.3)
    assert ctx.tick(0.28)  # the late tick, at once, with that scan
    events = [("tick", 0.3, None), ("arrival", 0.38, 0.4), ("tick", 0.4, None),
              ("arrival", 0.48, 0.5), ("tick", 0.5, None)]
    done = [(kind, t) for kind, t, stamp in events
            if (ctx.arrived(t, stamp) if kind == "arrival" else ctx.tick(t))]
    assert done == [("tick", 0.3), ("tick", 0.4), ("tick", 0.5)]  # back on the grid
    # The control: data off the grid, the periodic iteration not yet due, iterate on arrival.
    assert ctx.arrived(0.53, stamp=0.53)


def test_vff_iterates_on_its_scans_as_they_arrive_when_told():
    _vff, ctx = make_schema(VFF, "vff")
    assert ctx.iterates_on == set()  # the simulator's scans fall on its grid
    _vff, ctx = make_schema(VFF, "vff", "iterate_on_scan=true")
    assert ctx.iterates_on == {ctx.keys.laser}


def test_preconditions_are_reported_and_a_failing_hook_does_not_stop_the_loop():
    ctx = hosted(ready=True)
    ctx.command(CHECKING, {})
    assert ctx.iterate_now(0.0)
    ctx.schema.preconditions = lambda: 1 / 0  # type: ignore[method-assign]
    assert not ctx.iterate_now(0.1)  # a raising preconditions counts as not holding
    ctx.schema.iterate = lambda: [][0]  # type: ignore[method-assign]
    ctx.iterate_now(0.2)
    assert [r.preconditions for r in ctx.reports] == [True, False, False]


def test_a_perceptive_schema_is_only_ever_slept_or_active():
    ctx = hosted(Perceiver)
    ctx.command(READY, {})
    assert ctx.state is ACTIVE
    ctx.tick(0.0)
    assert "preconditions" not in ctx.schema.calls  # perceptive schemas have none
    assert not ctx.command_motors(1.0, 0.0)  # and never drive


def test_modulation_obeys_the_one_type_rule():
    ctx = hosted()
    ctx.command(ACTIVE, {"gain": 3, "ready": "yes", "unknown": 1, "period": 0.2})
    assert ctx.schema.params["gain"] == 3.0 and isinstance(ctx.schema.params["gain"], float)
    assert ctx.schema.params["ready"] is False  # a string is not a bool: refused
    assert "unknown" not in ctx.schema.params
    assert ctx.schema.period == 0.2


class Banded(Recorder):
    """Refuses a band whose low end is not below its high end, as a real schema's settings do."""

    def on_modulate(self, changed: dict[str, Any]) -> None:
        super().on_modulate(changed)
        if self.params["low"] >= self.params["high"]:
            raise ValueError("need low < high")


def test_a_modulation_the_schema_refuses_is_undone(caplog):
    ctx = hosted(Banded, low=0.2, high=0.8)
    ctx.command(ACTIVE, {"low": 1.0})  # in range alone, above high together
    assert (ctx.schema.params["low"], ctx.schema.params["high"]) == (0.2, 0.8)
    # The refused values were tried, then the previous ones restored through the same hook.
    modulations = [call for call in ctx.schema.calls if call.startswith("on_modulate")]
    assert modulations == ["on_modulate ['low']", "on_modulate ['low']"]
    assert "modulation {'low': 1.0} refused: need low < high" in caplog.text
    assert "Traceback" not in caplog.text
    ctx.command(ACTIVE, {"low": 0.5})  # a consistent one still applies
    assert ctx.schema.params["low"] == 0.5


def test_follow_gradient_refuses_angle_ok_beyond_angle_stop(caplog):
    schema, ctx = make_schema(FollowGradient, "follow-gradient")
    ctx.command(CHECKING, {"angle_ok": 1.0})  # its default angle_stop is 0.8 rad
    assert schema.params["angle_ok"] == node_params("follow-gradient")["angle_ok"]
    assert "refused: need 0 <= angle_ok < angle_stop" in caplog.text
    assert "hook of follow-gradient failed" not in caplog.text
