"""The goal protocol's follower (accepted → feedback → one result; rejected, preempted,
cancelled) fed with Navigation's messages, and goal ids unique across processes."""

from __future__ import annotations

import multiprocessing
import uuid

import pytest

from jde_runtime.wire.codec import MalformedMessage
from operator_tools.goal_follower import (
    Accepted,
    Feedback,
    GoalRun,
    GoalTracker,
    Outcome,
    new_goal,
    new_goal_id,
)
from schemas.navigation_messages import GoalRequest, GoalResult, NavigationStatus, goal_tag
from schemas.navigation_parameters import MAX_GOAL_ID

IDS_PER_PROCESS = 20_000
PROCESSES = 4


def status(goal, phase: str, accepted: bool = True, reason: str = "", left: float = 5.0,
           named: bool = True) -> NavigationStatus:
    return NavigationStatus(goal_id=goal.goal_id, goal=goal.name if named else "",
                            accepted=accepted, phase=phase, reason=reason, distance_left=left,
                            speed=0.5, in_control="vff", goal_x=goal.x, goal_y=goal.y)


def result(goal, outcome: str, reason: str = "", message: str = "") -> GoalResult:
    return GoalResult(goal=goal.name, goal_id=goal.goal_id, result=outcome, reason=reason,
                      message=message, elapsed_s=12.5)


def kinds(events) -> list[str]:
    return [type(event).__name__ for event in events]


def test_accepted_then_feedback_then_one_result():
    goal = new_goal(4.0, 2.0)
    tracker = GoalTracker(goal)
    # Another goal's status (the previous run still reported) is no news of this one.
    assert tracker.on_status(status(new_goal(1.0, 1.0), "driving")) == []
    assert kinds(tracker.on_status(status(goal, "planning", accepted=False))) == ["Feedback"]
    events = tracker.on_status(status(goal, "planning"))
    assert kinds(events) == ["Accepted", "Feedback"] and isinstance(events[0], Accepted)
    events = tracker.on_status(status(goal, "driving", left=3.0))
    assert kinds(events) == ["Feedback"]  # accepted once only
    assert isinstance(events[0], Feedback)
    feedback = events[0].status
    assert (feedback.distance_left, feedback.speed, feedback.in_control) == (3.0, 0.5, "vff")
    assert tracker.outcome is None
    [ended] = tracker.on_result(result(goal, "arrived"))
    assert isinstance(ended, Outcome) and ended.arrived and ended.elapsed_s == 12.5
    assert ended.status is not None and ended.status.phase == "driving"
    # One result: what comes after it is not another.
    assert tracker.on_result(result(goal, "failed", "stuck")) == []
    assert tracker.on_status(status(goal, "failed", reason="stuck")) == []
    assert tracker.outcome is ended


def test_a_goal_navigation_refuses_is_rejected_with_its_reason():
    goal = new_goal(3.0, 5.5)
    tracker = GoalTracker(goal)
    tracker.on_status(status(goal, "planning", accepted=False))
    events = tracker.on_status(status(goal, "failed", accepted=False,
                                      reason="goal_in_obstacle"))
    assert kinds(events) == ["Feedback", "Outcome"]  # the status that ended it, first
    assert (events[-1].result, events[-1].reason) == ("rejected", "goal_in_obstacle")
    assert not tracker.accepted
    # The same from the result alone (its status lost).
    alone = GoalTracker(goal)
    [ended] = alone.on_result(result(goal, "rejected", "goal_outside_map"))
    assert (ended.result, ended.reason) == ("rejected", "goal_outside_map")


def test_a_goal_navigation_never_answers_is_rejected():
    silent = GoalRun(new_goal(1.0, 1.0), accept_wait_s=0.0)
    event = silent.next_event(0.0)
    assert isinstance(event, Outcome) and event.result == "rejected"
    assert "did not take the goal" in event.message
    # Positive control: a goal that answered in time is not rejected by its silence after.
    answered = GoalRun(new_goal(1.0, 1.0), accept_wait_s=0.0)
    answered.feed(answered.tracker.on_status(status(answered.goal, "planning")))
    assert kinds([answered.next_event(0.0), answered.next_event(0.0)]) == ["Accepted",
                                                                          "Feedback"]
    assert answered.next_event(0.0) is None and answered.outcome is None


def test_a_newer_goal_preempts_the_running_one():
    first, second = new_goal(9.0, 1.0), new_goal(4.0, 2.0)
    tracker = GoalTracker(first)
    tracker.on_status(status(first, "driving"))
    [ended] = tracker.on_result(result(first, "preempted", "preempted",
                                       "superseded by a new goal"))
    assert (ended.result, ended.reason) == ("preempted", "preempted")
    # Its result lost: Navigation's status of the newer goal tells it all the same.
    lost = GoalTracker(first)
    lost.on_status(status(first, "driving"))
    [ended] = lost.on_status(status(second, "planning", accepted=False))
    assert ended.result == "preempted" and second.name in ended.message
    # Positive control: an idle status (a Navigation that restarted) preempts nothing.
    restarted = GoalTracker(first)
    restarted.on_status(status(first, "driving"))
    assert restarted.on_status(NavigationStatus()) == []
    assert restarted.outcome is None
    # A restarted Navigation never heard the uuid: its tag alone still names the goal.
    assert kinds(restarted.on_status(status(first, "driving", named=False))) == ["Feedback"]


def test_a_cancelled_goal_ends_cancelled():
    goal = new_goal(9.0, 1.0)
    tracker = GoalTracker(goal)
    tracker.on_status(status(goal, "driving"))
    events = tracker.on_status(status(goal, "failed", reason="cancelled"))
    assert (events[-1].result, events[-1].reason) == ("cancelled", "cancelled")
    assert tracker.on_result(result(goal, "cancelled", "cancelled")) == []


def _ids(count: int, start: multiprocessing.synchronize.Barrier) -> list[str]:
    start.wait(30)  # every process generates at the same time
    return [new_goal_id() for _ in range(count)]


def test_goal_ids_are_unique_across_processes_and_well_formed():
    context = multiprocessing.get_context("spawn")  # no state shared by a fork
    start = context.Manager().Barrier(PROCESSES)
    with context.Pool(PROCESSES) as pool:
        batches = pool.starmap(_ids, [(IDS_PER_PROCESS, start)] * PROCESSES)
    ids = [name for batch in batches for name in batch]
    assert len(ids) == PROCESSES * IDS_PER_PROCESS
    assert len(set(ids)) == len(ids)
    for name in ids[:: IDS_PER_PROCESS // 10]:
        assert len(name) == 32 and uuid.UUID(hex=name).version == 4
        assert 1 <= goal_tag(name) <= MAX_GOAL_ID and float(goal_tag(name)).is_integer()
    # The tags the modulation carries (36 bits) collide no more than chance says: among 80 000
    # uniform tags ≈ 0.05 colliding pairs are expected, more than 3 has a chance of ~1e-7 (a
    # tag of 20 bits, or one taken from a clock, would collide thousands of times).
    expected = len(ids) * (len(ids) - 1) / 2 / 2 ** 36
    assert expected < 0.1
    assert len(ids) - len({goal_tag(name) for name in ids}) <= 3


def test_a_goal_request_must_name_its_goal_and_tag_it_right():
    name = new_goal_id()
    good = GoalRequest(goal=name, goal_id=goal_tag(name), goal_x=1.0, goal_y=2.0)
    assert GoalRequest.decode(good.encode()) == good  # positive control
    for bad in (dict(goal=name.upper()), dict(goal=name[:-1]), dict(goal=name + "0"),
                dict(goal_id=goal_tag(name) + 1), dict(goal="g" * 32)):
        fields = {"goal": name, "goal_id": goal_tag(name), **bad}
        with pytest.raises(MalformedMessage):
            GoalRequest.decode(GoalRequest(**fields, goal_x=1.0, goal_y=2.0).encode())
