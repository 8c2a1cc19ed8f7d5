"""The hierarchy's rules, step by step and without transport: wake, selection, refusals,
multi-level motor ownership, deaths."""

from __future__ import annotations

import pytest

from jde_runtime.hierarchy import Hierarchy, RequestRefused
from jde_runtime.protocol import OPERATOR
from jde_runtime.states import SchemaKind, SchemaState

ACT, PER = SchemaKind.ACTUATION, SchemaKind.PERCEPTIVE
SLEPT, CHECKING, READY, ACTIVE = (SchemaState.SLEPT, SchemaState.CHECKING, SchemaState.READY,
                                  SchemaState.ACTIVE)


class Rig:
    """A hierarchy whose notifications are recorded and whose parents arbitrate by a list."""

    def __init__(self, **kinds: SchemaKind) -> None:
        self.notes: list[tuple[str, SchemaState, str]] = []
        self.choices: dict[str, list[str]] = {}  # parent → priority order
        self.asked: list[tuple[str, list[str], list[str]]] = []
        self.h = Hierarchy(self._notify, self._arbitrate)
        for name, kind in kinds.items():
            self.h.appeared(name, kind, 0.1, {"goal": 0})

    def _notify(self, name, state, params, reason):
        self.notes.append((name, state, reason))

    def _arbitrate(self, parent, ready, awake):
        self.asked.append((parent, ready, awake))
        return next((name for name in self.choices.get(parent, []) if name in ready), None)

    def state(self, name: str) -> SchemaState:
        return self.h.schemas[name].state

    def states(self, name: str) -> list[SchemaState]:
        """Every state notified for ``name``, repeats collapsed."""
        sequence: list[SchemaState] = []
        for who, state, _ in self.notes:
            if who == name and (not sequence or sequence[-1] is not state):
                sequence.append(state)
        return sequence

    def report(self, name: str, holds: bool) -> None:
        self.h.report(name, preconditions=holds, stamp=0.0, wall=0.0, duration=0.0,
                      reported_state=self.state(name))


def test_wake_then_preconditions_then_selection_step_by_step():
    rig = Rig(root=ACT, eyes=PER)
    rig.h.request(OPERATOR, "root", "wake", {})
    assert rig.state("root") is CHECKING
    rig.report("root", False)
    assert rig.state("root") is CHECKING
    rig.report("root", True)  # the only READY root: it wins
    assert rig.states("root") == [SLEPT, CHECKING, READY, ACTIVE]
    rig.h.request("root", "eyes", "wake", {})
    assert rig.states("eyes") == [SLEPT, ACTIVE]  # perceptive: never CHECKING or READY
    rig.report("eyes", False)
    assert rig.state("eyes") is ACTIVE


@pytest.mark.parametrize("requester, target, action, awake_first, why", [
    (OPERATOR, "ghost", "wake", False, "unknown"),
    ("a", "a", "wake", False, "itself"),
    ("a", "b", "wake", False, "not ACTIVE"),
    ("eyes", "b", "wake", True, "perceptive"),
    (OPERATOR, "a", "modulate", False, "asleep"),
    (OPERATOR, "b", "sleep", True, "belongs to parent"),
    (OPERATOR, "a", "explode", True, "unknown action"),
])
def test_requests_the_rules_do_not_allow_are_refused(requester, target, action, awake_first,
                                                      why):
    rig = Rig(parent=ACT, a=ACT, b=ACT, eyes=PER)
    if awake_first:
        rig.h.request(OPERATOR, "parent", "wake", {})
        rig.report("parent", True)
        rig.h.request("parent", "eyes", "wake", {})
        rig.h.request("parent", "b", "wake", {})
        if target == "a":
            rig.h.request(OPERATOR, "a", "wake", {})
    before = list(rig.notes)
    with pytest.raises(RequestRefused, match=why):
        rig.h.request(requester, target, action, {"goal": 1})
    assert rig.notes == before  # a refused request changes nothing


def test_a_dead_schema_cannot_be_woken():
    rig = Rig(a=ACT)
    rig.h.died("a")
    with pytest.raises(RequestRefused, match="dead"):
        rig.h.request(OPERATOR, "a", "wake", {})


def test_the_motors_belong_to_the_deepest_active_actuation_schema():
    rig = Rig(parent=ACT, child=ACT, eyes=PER)
    assert rig.h.motor_owner() is None
    rig.h.request(OPERATOR, "parent", "wake", {})
    rig.report("parent", True)
    assert rig.h.motor_owner() == "parent"  # a commanding parent drives itself
    rig.h.request("parent", "eyes", "wake", {})
    assert rig.h.motor_owner() == "parent"  # a perceptive child takes nothing
    rig.h.request("parent", "child", "wake", {})
    assert rig.h.motor_owner() == "parent"  # CHECKING child: still the parent's
    rig.report("child", True)
    assert rig.h.motor_owner() == "child"
    rig.report("child", False)  # the only child no longer READY: the parent picks nobody
    assert rig.state("child") is CHECKING
    assert rig.h.motor_owner() == "parent"
    rig.report("parent", False)  # the root loses: its whole subtree sleeps
    assert rig.state("parent") is CHECKING
    assert rig.state("child") is SLEPT and rig.state("eyes") is SLEPT
    assert rig.h.motor_owner() is None


def test_several_ready_siblings_are_settled_by_the_parent():
    rig = Rig(parent=ACT, a=ACT, b=ACT)
    rig.choices["parent"] = ["b", "a"]
    rig.h.request(OPERATOR, "parent", "wake", {})
    rig.report("parent", True)
    rig.h.request("parent", "a", "wake", {})
    rig.h.request("parent", "b", "wake", {})
    rig.report("a", True)
    assert rig.state("a") is ACTIVE  # the only READY one, no arbitration
    assert rig.asked == []
    rig.report("b", True)
    assert rig.asked[-1] == ("parent", ["a", "b"], ["a", "b"])
    assert rig.state("b") is ACTIVE and rig.state("a") is READY
    assert rig.h.motor_owner() == "b"


def test_an_arbitration_naming_a_stranger_is_ignored():
    rig = Rig(parent=ACT, a=ACT, b=ACT, other=ACT)
    rig.choices["parent"] = ["other"]
    rig.h.request(OPERATOR, "parent", "wake", {})
    rig.report("parent", True)
    rig.h.request("parent", "a", "wake", {})
    rig.h.request("parent", "b", "wake", {})
    rig.report("a", True)
    rig.report("b", True)
    assert rig.h.motor_owner() == "parent"
    assert {rig.state("a"), rig.state("b")} == {READY}


def test_when_the_active_sibling_dies_the_level_selects_again():
    rig = Rig(parent=ACT, a=ACT, b=ACT, grandchild=ACT)
    rig.choices["parent"] = ["a", "b"]
    rig.h.request(OPERATOR, "parent", "wake", {})
    rig.report("parent", True)
    rig.h.request("parent", "a", "wake", {})
    rig.h.request("parent", "b", "wake", {})
    rig.report("a", True)
    rig.report("b", True)
    assert rig.state("a") is ACTIVE
    rig.h.request("a", "grandchild", "wake", {})
    rig.h.died("a")
    assert rig.state("grandchild") is SLEPT  # the dead schema's subtree sleeps
    assert rig.state("b") is ACTIVE  # the only READY one left
    assert rig.h.motor_owner() == "b"
    assert not rig.h.schemas["a"].alive


def test_a_restarted_schema_comes_back_slept_and_its_subtree_sleeps():
    rig = Rig(parent=ACT, child=ACT)
    rig.h.request(OPERATOR, "parent", "wake", {})
    rig.report("parent", True)
    rig.h.request("parent", "child", "wake", {})
    rig.h.appeared("parent", ACT, 0.2, {})
    assert rig.state("parent") is SLEPT and rig.state("child") is SLEPT
    assert rig.h.motor_owner() is None


def test_modulation_reaches_an_awake_child_with_its_parameters():
    rig = Rig(parent=ACT, child=ACT)
    rig.h.request(OPERATOR, "parent", "wake", {})
    rig.report("parent", True)
    rig.h.request("parent", "child", "wake", {"goal": 1})
    rig.h.request("parent", "child", "modulate", {"goal": 2})
    assert rig.h.schemas["child"].params["goal"] == 2
    assert rig.notes[-1] == ("child", CHECKING, "modulated")
