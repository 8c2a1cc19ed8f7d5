"""Recovery: what the robot does when it has stopped getting nearer the goal — back off a
little, turn to the field's direction (or, on later attempts, away from it to either side),
and hand back, a bounded number of times.

:class:`StallMonitor` tells a stall from the distance left to the goal (Navigation's status):
no fall by ``progress`` m within ``stall_s`` s of sim time, not counting the time the robot
was yielding to a mover on purpose. :class:`Manoeuvre` is one attempt, stepped every
iteration from the pose; it ends by itself (done, or its time is up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from navigation.follow import wrap_angle


@dataclass(frozen=True)
class RecoveryParams:
    stall_s: float = 8.0  # s without progress before an attempt
    progress: float = 0.3  # m the distance left must fall by
    attempts: int = 3  # per goal
    back_off: float = 0.3  # m backwards (along where the robot came from)
    back_speed: float = 0.2  # m/s
    back_s: float = 3.0  # s at most backing off
    turn_speed: float = 1.0  # rad/s
    turn_tolerance: float = 0.15  # rad
    turn_s: float = 4.0  # s at most turning
    side_turn: float = 1.2  # rad: later attempts face this far to one side, then the other

    def __post_init__(self) -> None:
        if min(self.stall_s, self.progress, self.back_speed, self.back_s, self.turn_speed,
               self.turn_tolerance, self.turn_s) <= 0:
            raise ValueError("recovery times, speeds and tolerances must be > 0")
        if self.attempts < 0 or self.back_off < 0 or self.side_turn < 0:
            raise ValueError("attempts, back_off and side_turn must be >= 0")


class StallMonitor:
    """Lowest distance left, and since when (s sim time)."""

    def __init__(self, params: RecoveryParams) -> None:
        self.params = params
        self.reset(0.0)

    def reset(self, now: float) -> None:
        self.best = math.inf
        self.since = now

    def update(self, now: float, left: float, yielding: bool = False) -> bool:
        """Feed the distance left (m; < 0 unknown) at ``now``; True when stalled."""
        if yielding or now < self.since:
            self.reset(now)
            return False
        if left >= 0.0 and left < self.best - self.params.progress:
            self.best, self.since = left, now
        return now - self.since > self.params.stall_s


class Manoeuvre:
    """One attempt: back off, then face ``heading_offset`` rad from the field's direction."""

    def __init__(self, params: RecoveryParams, start: tuple[float, float, float], now: float,
                 heading_offset: float = 0.0) -> None:
        self.params = params
        self.start = start
        self.offset = heading_offset
        self.phase = "back" if params.back_off > 0 else "turn"
        self.phase_since = now
        self.done = False

    def step(self, pose: tuple[float, float, float], now: float,
             direction: float | None, behind_free: bool = True) -> tuple[float, float]:
        """(V m/s, W rad/s) at ``pose``, ``direction`` the field's (rad world, None: none);
        ``behind_free``: the way back is free (the laser does not see behind: the caller
        asks the map), else backing off ends."""
        p = self.params
        if self.phase == "back":
            moved = math.hypot(pose[0] - self.start[0], pose[1] - self.start[1])
            if moved < p.back_off and now - self.phase_since < p.back_s and behind_free:
                return -p.back_speed, 0.0
            self.phase, self.phase_since = "turn", now
        if self.phase == "turn" and direction is not None:
            error = wrap_angle(direction + self.offset - pose[2])
            if abs(error) > p.turn_tolerance and now - self.phase_since < p.turn_s:
                return 0.0, math.copysign(p.turn_speed, error)
        self.done = True
        return 0.0, 0.0


def heading_offset(attempt: int, params: RecoveryParams) -> float:
    """The first attempt faces the field's direction, the next ones to its left, then its
    right, ... (rad)."""
    if attempt == 0:
        return 0.0
    return params.side_turn if attempt % 2 else -params.side_turn
