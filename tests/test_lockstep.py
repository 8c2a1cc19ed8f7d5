"""Lockstep without transport: the runtime's scheduler (who iterates when, one at a time, in
a fixed order; what the world is granted; the bounded wait) and the simulator's step gate."""

from __future__ import annotations

import math
import time

import pytest

from jde_runtime.core.hierarchy import Hierarchy
from jde_runtime.core.lockstep import Lockstep
from jde_runtime.core.states import SchemaKind, SchemaState
from jde_runtime.wire.keys import OPERATOR
from jde_runtime.wire.runtime_messages import StepGrant
from simulator.sim_lockstep import StepGate

ACT, PER = SchemaKind.ACTUATION, SchemaKind.PERCEPTIVE


class Rig:
    """A hierarchy (navigation → planner, driver, guard) and a Lockstep whose orders, grants
    and give-ups are recorded, on a clock the test moves."""

    def __init__(self, wait_s: float = 2.0) -> None:
        self.now = 0.0
        self.orders: list[tuple[str, int, float]] = []
        self.grants: list[tuple[int, float | None]] = []
        self.replayed: list[object] = []
        self.hierarchy = Hierarchy(lambda *_: None, lambda parent, ready, awake:
                                   ready[0] if ready else None)
        for name, kind, period in (("navigation", ACT, 0.2), ("planner", PER, 0.1),
                                   ("driver", ACT, 0.1), ("guard", ACT, 0.1)):
            self.hierarchy.appeared(name, kind, period, {})
        self.lockstep = Lockstep(self.hierarchy, lambda *order: self.orders.append(order),
                                 lambda *grant: self.grants.append(grant),
                                 self.hierarchy.mark_stale, wait_s, clock=lambda: self.now,
                                 replay=self.replayed.append)

    def report(self, name: str, holds: bool = True, stamp: float = 0.0) -> None:
        record = self.hierarchy.schemas[name]
        self.hierarchy.report(name, preconditions=holds, stamp=stamp, wall=0.0, duration=0.0,
                              reported_state=record.state)

    def iterate(self, name: str, stamp: float, period: float, holds: bool = True) -> None:
        """What the schema process does with an order: report, then IterationDone."""
        assert (name, self.lockstep.run, stamp) in self.orders[-3:]
        self.report(name, holds, stamp)
        self.lockstep.done(name, self.lockstep.run, stamp, True,
                           (math.floor(stamp / period + 1e-6) + 1) * period)

    def navigation_active(self) -> None:
        self.hierarchy.request(OPERATOR, "navigation", "wake", {"goal_id": 1})
        self.lockstep.clock(0, 0.0, held=True)
        self.iterate("navigation", 0.0, 0.2)
        assert self.hierarchy.schemas["navigation"].state is SchemaState.ACTIVE


def test_rounds_parents_first_then_the_next_instant_is_granted():
    rig = Rig()
    rig.navigation_active()
    assert rig.grants == [(0, 0.2)]  # nobody else is awake: up to Navigation's next instant
    rig.lockstep.clock(0, 0.2, held=True)
    assert rig.orders[-1] == ("navigation", 0, 0.2)
    # While Navigation iterates it wakes its children; they iterate at once, after it.
    for child in ("planner", "driver", "guard"):
        rig.hierarchy.request("navigation", child, "wake", {})
    rig.lockstep.update()
    assert len(rig.orders) == 2, "nobody is asked before Navigation's iteration is over"
    rig.iterate("navigation", 0.2, 0.2)
    for stamp, following in ((0.2, 0.3), (0.3, 0.4)):  # Navigation (0.4) is not due at 0.3
        # The perceptive planner alone first: the drivers act on what it published then.
        assert rig.orders[-1] == ("planner", 0, stamp)
        rig.iterate("planner", stamp, 0.1)
        assert rig.orders[-2:] == [("driver", 0, stamp), ("guard", 0, stamp)]  # one round
        granted = len(rig.grants)
        rig.iterate("guard", stamp, 0.1)
        assert len(rig.grants) == granted, "the world waits for every due schema"
        rig.iterate("driver", stamp, 0.1)
        assert rig.grants[-1] == (0, pytest.approx(following))
        rig.lockstep.clock(0, following, held=True)
    assert rig.orders[-1][0] == "navigation"


def test_what_a_round_says_is_handled_in_its_order_whatever_came_first():
    rig = Rig()
    rig.navigation_active()
    rig.lockstep.clock(0, 0.2, held=True)
    rig.hierarchy.request("navigation", "driver", "wake", {})
    rig.hierarchy.request("navigation", "guard", "wake", {})
    assert not rig.lockstep.holds_back("navigation"), "a round of one: handled as it comes"
    rig.iterate("navigation", 0.2, 0.2)
    lockstep = rig.lockstep
    assert lockstep.holds_back("driver") and lockstep.holds_back("guard")
    lockstep.keep("guard", ("report", "guard"))
    lockstep.keep("guard", ("motors", "guard"))
    lockstep.done("guard", 0, 0.2, True, 0.3)
    lockstep.keep("driver", ("report", "driver"))
    assert rig.replayed == [], "kept until every schema of the round answered"
    lockstep.done("driver", 0, 0.2, True, 0.3)
    assert rig.replayed == [("report", "driver"), ("report", "guard"), ("motors", "guard")]
    assert not lockstep.holds_back("driver")


def test_a_silent_schema_is_given_up_then_asked_without_waiting_until_it_answers():
    rig = Rig(wait_s=2.0)
    rig.navigation_active()
    rig.lockstep.clock(0, 0.2, held=True)
    rig.hierarchy.request("navigation", "driver", "wake", {})
    rig.iterate("navigation", 0.2, 0.2)
    assert rig.orders[-1] == ("driver", 0, 0.2)
    rig.now = 1.9
    rig.lockstep.check()
    assert len(rig.grants) == 1, "still within the bounded wait"
    rig.now = 2.1
    rig.lockstep.check()
    assert rig.hierarchy.schemas["driver"].stale  # the robot is held as for any hung schema
    assert rig.grants[-1] == (0, pytest.approx(0.3)), "the world goes on without it"
    rig.lockstep.clock(0, 0.3, held=True)  # asked at its instants, not waited for
    assert rig.orders[-1] == ("driver", 0, 0.3)
    assert rig.grants[-1] == (0, pytest.approx(0.4))
    rig.lockstep.clock(0, 0.4, held=True)
    assert rig.orders[-2:] == [("driver", 0, 0.4), ("navigation", 0, 0.4)]
    rig.iterate("navigation", 0.4, 0.2)
    assert rig.grants[-1] == (0, pytest.approx(0.5))
    # Its late answer to 0.2 changes nothing; its report brings it back, due at once.
    rig.lockstep.done("driver", 0, 0.2, True, 0.3)
    rig.report("driver", stamp=0.4)
    assert not rig.hierarchy.schemas["driver"].stale
    rig.lockstep.update()
    rig.lockstep.clock(0, 0.5, held=True)
    assert rig.orders[-1] == ("driver", 0, 0.5)
    count = len(rig.grants)
    rig.lockstep.update()
    assert len(rig.grants) == count, "a fresh schema is waited for again"


def test_a_wake_while_the_world_runs_free_holds_it_at_once():
    rig = Rig()
    rig.lockstep.clock(0, 0.0, held=True)
    assert rig.grants == [(0, None)]  # nobody awake: free
    rig.lockstep.clock(0, 7.3, held=False)  # the first clock of a run only; but say it
    rig.hierarchy.request(OPERATOR, "navigation", "wake", {})
    rig.lockstep.update()
    assert rig.grants[-1] == (0, 7.3)  # hold now (wherever the world is by then)
    rig.lockstep.clock(0, 7.41, held=True)
    assert rig.orders == [("navigation", 0, 7.41)]


def test_a_new_run_makes_every_awake_schema_iterate_at_its_first_instant():
    rig = Rig()
    rig.navigation_active()
    rig.hierarchy.request("navigation", "driver", "wake", {})
    rig.lockstep.clock(0, 0.2, held=True)
    rig.iterate("navigation", 0.2, 0.2)
    rig.iterate("driver", 0.2, 0.1)
    rig.lockstep.clock(1, 0.0, held=False)  # a reset: the simulator holds at its start
    assert rig.orders[-1] == ("driver", 0, 0.2)
    rig.lockstep.done("driver", 0, 0.3, True, 0.4)  # an answer of the old run: ignored
    rig.lockstep.clock(1, 0.0, held=True)
    assert rig.orders[-1] == ("navigation", 1, 0.0)
    rig.iterate("navigation", 0.0, 0.2)
    assert rig.orders[-1] == ("driver", 1, 0.0)
    rig.iterate("driver", 0.0, 0.1)
    rig.lockstep.clock(1, 0.2, held=True)
    rig.iterate("navigation", 0.2, 0.2)
    rig.iterate("driver", 0.2, 0.1)
    # A restarted simulator counts its runs from 0 again: its time going back is a new run.
    rig.lockstep.clock(1, 0.0, held=True)
    assert rig.orders[-1] == ("navigation", 1, 0.0)


def test_step_gate_holds_at_the_grant_and_gives_up_on_a_silent_runtime():
    gate = StepGate(wait_s=0.2)
    assert gate.may_step(0, 0.0) and gate.idle(0), "no runtime alive: nobody to wait for"
    gate.on_runtime(True)
    assert not gate.may_step(0, 0.0), "a run starts held"
    assert gate.holding(0, 0.0) and not gate.holding(0, 0.0)  # announced once
    gate.on_grant(StepGrant(run=0, until=0.1))
    assert gate.may_step(0, 0.09) and not gate.may_step(0, 0.1 - 1e-9) and not gate.idle(0)
    assert not gate.may_step(1, 0.0), "a grant of another run does not count"
    gate.on_grant(StepGrant(run=0, free=True))
    assert gate.may_step(0, 55.0) and gate.idle(0)
    gate.on_grant(StepGrant(run=0, until=60.0))
    assert not gate.may_step(0, 60.0)
    gate.holding(0, 60.0)
    began = time.monotonic()
    while not gate.may_step(0, 60.0):
        assert time.monotonic() - began < 5.0, "the bounded wait never ended"
        gate.wait()
    assert gate.gave_up == 1 and time.monotonic() - began >= 0.2
    gate.on_grant(StepGrant(run=0, until=60.5))  # it grants again: obeyed again
    assert not gate.may_step(0, 60.5)
    gate.on_runtime(False)
    assert gate.may_step(0, 60.5), "a dead runtime does not freeze the world"
