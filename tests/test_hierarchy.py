"""The hierarchy's rules, step by step and without transport: wake, selection, refusals,
multi-level motor ownership, deaths."""

from __future__ import annotations

import pytest

from jde_runtime.core.hierarchy import Hierarchy, RequestRefused
from jde_runtime.core.states import SchemaKind, SchemaState
from jde_runtime.wire.keys import OPERATOR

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

    def active_root(self, root: str, *children: str) -> None:
        """The operator wakes ``root``, it wins, and it wakes ``children``."""
        self.h.request(OPERATOR, root, "wake", {})
        self.report(root, True)
        for child in children:
            self.h.request(root, child, "wake", {})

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
    rig.active_root("parent", "a", "b")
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
    rig.active_root("parent", "a", "b")
    rig.report("a", True)
    rig.report("b", True)
    assert rig.h.motor_owner() == "parent"
    assert {rig.state("a"), rig.state("b")} == {READY}


def test_when_the_active_sibling_dies_the_level_selects_again():
    rig = Rig(parent=ACT, a=ACT, b=ACT, grandchild=ACT)
    rig.choices["parent"] = ["a", "b"]
    rig.active_root("parent", "a", "b")
    rig.report("a", True)
    rig.report("b", True)
    assert rig.state("a") is ACTIVE
    rig.h.request("a", "grandchild", "wake", {})
    rig.h.died("a")
    assert rig.state("grandchild") is SLEPT  # the dead schema's subtree sleeps
    assert rig.state("b") is ACTIVE  # the only READY one left
    assert rig.h.motor_owner() == "b"
    assert not rig.h.schemas["a"].alive


def test_a_restarted_child_comes_back_slept_and_its_subtree_sleeps():
    rig = Rig(parent=ACT, child=ACT, grandchild=ACT)
    rig.h.request(OPERATOR, "parent", "wake", {})
    rig.report("parent", True)
    rig.h.request("parent", "child", "wake", {})
    rig.report("child", True)
    rig.h.request("child", "grandchild", "wake", {})
    rig.h.appeared("child", ACT, 0.2, {})
    assert rig.state("child") is SLEPT and rig.state("grandchild") is SLEPT
    assert rig.h.schemas["child"].restarts == 1
    assert rig.h.motor_owner() == "parent"


def test_the_operators_goal_survives_a_restart_of_the_root():
    rig = Rig(root=ACT, child=ACT)
    rig.h.request(OPERATOR, "root", "wake", {"goal": 7})
    rig.report("root", True)
    rig.h.request("root", "child", "wake", {})
    rig.h.died("root")
    assert rig.state("root") is SLEPT and rig.state("child") is SLEPT
    rig.h.appeared("root", ACT, 0.2, {"goal": 0})  # a new process, its defaults
    assert rig.state("root") is CHECKING  # woken again by the standing request …
    assert rig.h.schemas["root"].params["goal"] == 7  # … with the operator's parameters
    assert rig.notes[-1] == ("root", CHECKING, "resumed after a restart")
    rig.h.request(OPERATOR, "root", "sleep", {})  # a cancel ends the standing request
    rig.h.appeared("root", ACT, 0.2, {"goal": 0})
    assert rig.state("root") is SLEPT


def test_a_root_awake_under_a_previous_runtime_resumes_with_its_own_parameters():
    rig = Rig()
    rig.h.appeared("root", ACT, 0.2, {"goal": 5}, resume=True)
    assert rig.state("root") is CHECKING and rig.h.schemas["root"].params["goal"] == 5
    assert rig.h.standing["root"] == {"goal": 5}  # and its next restart resumes too
    rig.h.appeared("other", ACT, 0.2, {"goal": 5})
    assert rig.state("other") is SLEPT


def test_a_stale_motor_owner_holds_the_robot_until_it_reports_again():
    rig = Rig(root=ACT)
    rig.h.heard_now(10.0, 100.0)
    rig.h.request(OPERATOR, "root", "wake", {})
    rig.h.report("root", preconditions=True, stamp=10.0, wall=100.0, duration=0.0,
                 reported_state=CHECKING)
    assert rig.h.motor_owner() == "root"
    rig.h.check_stale(10.3, 100.3, periods=5, min_wall=1.0)  # 3 periods: not yet
    rig.h.check_stale(10.6, 100.6, periods=5, min_wall=1.0)  # 6 periods but 0.6 s wall
    assert rig.h.motor_owner() == "root"
    rig.h.check_stale(10.6, 101.5, periods=5, min_wall=1.0)
    assert rig.h.schemas["root"].stale and rig.h.motor_owner() is None
    assert rig.h.held_by() == "root is STALE"
    assert rig.notes[-1] == ("root", ACTIVE, "STALE")
    rig.h.report("root", preconditions=True, stamp=10.7, wall=101.6, duration=0.0,
                 reported_state=ACTIVE)
    assert not rig.h.schemas["root"].stale and rig.h.motor_owner() == "root"


def test_a_parent_never_drives_on_without_a_child_it_requires():
    rig = Rig(nav=ACT, follow=ACT, vff=ACT)
    rig.h.schemas["nav"].requires = ("follow", "vff")
    rig.h.request(OPERATOR, "nav", "wake", {})
    rig.report("nav", True)
    assert rig.h.motor_owner() == "nav"  # not delegating yet: its own (zero) commands
    rig.h.request("nav", "follow", "wake", {})
    assert rig.h.motor_owner() is None  # delegating, but vff is not awake
    assert rig.h.held_by() == "nav requires vff, which is not awake"
    rig.h.request("nav", "vff", "wake", {})
    rig.report("follow", True)
    assert rig.h.motor_owner() == "follow"
    rig.h.died("vff")
    assert rig.h.motor_owner() is None and "vff, which is DEAD" in rig.h.held_by()
    rig.h.appeared("vff", ACT, 0.1, {})  # restarted: asleep until nav wakes it again
    assert rig.h.motor_owner() is None
    rig.h.request("nav", "vff", "wake", {})
    assert rig.h.motor_owner() == "follow"


def test_modulation_reaches_an_awake_child_with_its_parameters():
    rig = Rig(parent=ACT, child=ACT)
    rig.h.request(OPERATOR, "parent", "wake", {})
    rig.report("parent", True)
    rig.h.request("parent", "child", "wake", {"goal": 1})
    rig.h.request("parent", "child", "modulate", {"goal": 2})
    assert rig.h.schemas["child"].params["goal"] == 2
    assert rig.notes[-1] == ("child", CHECKING, "modulated")
