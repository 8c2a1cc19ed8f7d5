"""One goal of Navigation, from its modulation to its outcome and trace, and what the goal's
protocol reports of it: its NavigationStatus (feedback while it lives) and its one GoalResult."""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from navigation.grid import inside, world_to_cell
from robot_interface.messages import Pose
from schemas.field_input import Field
from schemas.navigation_messages import (
    FailureReason,
    GoalResult,
    GradientField,
    NavigationPhase,
    NavigationStatus,
    run_result,
)
from schemas.trace import TraceRecorder


@dataclass
class Run:
    """One goal, from its modulation to its outcome and trace."""

    goal_id: int
    goal: tuple[float, float]  # m, world
    started: float  # s sim time (set again at the run's first iteration: see ``timed``)
    name: str = ""  # the goal's uuid, from its GoalRequest ("" until heard)
    phase: NavigationPhase = NavigationPhase.PLANNING
    reason: str = FailureReason.NONE
    accepted: bool = False  # the goal passed its checks on the map (it is not rejected)
    message: str = ""
    ended: float | None = None  # s sim time of the outcome
    map_failures: int = 0
    map_checked: bool = False
    planner_asked: float | None = None  # s sim time of the last wake of the planner
    drivers_asked: float | None = None  # s sim time drivers found asleep were last woken
    gradient: GradientField | None = None  # the planner's reply for this goal
    field: Field | None = None  # decoded, when the reply is ok
    route_m: float = 0.0  # m, the reference route of the first field (scores and SPL)
    sensed_at: float | None = None  # s sim time the planner was woken to track sensed cells
    best_distance: float = math.inf  # m, lowest distance_left by steps of stuck_progress
    best_at: float = 0.0  # s sim time
    recorder: TraceRecorder = dataclasses.field(default_factory=TraceRecorder)
    written: bool = False
    fields_seen: int = 0  # planner outputs heard before this plan was asked for (stale ones)
    earlier_s: float = 0.0  # s sim time spent on this goal in earlier simulations
    # A goal may come before Navigation has heard the stack's clock (its now() reads 0 then;
    # a ROS robot's clock is the epoch's seconds): the run's time starts at its first
    # iteration, which waits for the clock.
    timed: bool = False
    # Building the field costs wall time, whatever the sim rate: its timeout is in wall time.
    planning_since: float = dataclasses.field(default_factory=time.monotonic)

    def elapsed(self, now: float) -> float:
        """s sim time on this goal so far (over every simulation it lived through)."""
        return self.earlier_s + max(0.0, now - self.started)

    def result(self) -> GoalResult:
        """The goal's one result, once it has ended."""
        assert self.ended is not None
        return GoalResult(
            goal=self.name, goal_id=self.goal_id,
            result=run_result(self.phase, self.reason).value, reason=self.reason,
            message=self.message[:1000], elapsed_s=self.elapsed(self.ended), stamp=self.ended)

    def status(self, pose: Pose | None, now: float, in_control: str) -> NavigationStatus:
        """The goal's feedback at ``now``: where it stands, who drives."""
        left = -1.0
        if pose is not None:
            left = 0.0 if self.phase is NavigationPhase.ARRIVED else distance_left(
                self.field, pose.x, pose.y, self.goal)
        end = self.ended if self.ended is not None else now
        return NavigationStatus(
            goal_id=self.goal_id, goal=self.name, accepted=self.accepted, phase=self.phase,
            reason=self.reason, message=self.message[:1000], goal_x=self.goal[0],
            goal_y=self.goal[1], distance_left=left, speed=pose.v if pose else 0.0,
            in_control=in_control, stamp=now, elapsed_s=self.elapsed(end),
            route_m=self.route_m)


def distance_left(known: Field | None, x: float, y: float, goal: tuple[float, float]) -> float:
    """m to the goal along the target field at (x, y) (the nearest finite value of the 5×5
    vicinity when the robot's cell is impassable), else the straight-line distance."""
    straight = math.hypot(goal[0] - x, goal[1] - y)
    if known is None:
        return straight
    row, col = world_to_cell(x, y, known.resolution, known.origin)
    target = known.target
    if inside(target.shape, row, col) and math.isfinite(target[row, col]):
        return float(target[row, col])
    window = target[max(0, row - 2):max(0, row + 3), max(0, col - 2):max(0, col + 3)]
    finite = window[np.isfinite(window)]
    return float(finite.min()) if finite.size else straight
