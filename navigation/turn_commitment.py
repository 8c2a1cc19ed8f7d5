"""Holding a turn in place to its end.

A driver that turns in place towards a direction chosen from what its 180° laser sees
changes what it sees as it turns: the obstacles on the side it turns to come into view and
the ones it turns from leave it. Choosing again at every scan, VFF turned back before it had
got round (BARN without a map: turning to and fro in a pocket for the rest of the run). A
commitment keeps the direction of a turn in place until the robot faces it, or for at most
``max_s``; then the driver chooses again, facing the way it chose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from navigation.follow import wrap_angle


@dataclass
class TurnCommitment:
    tolerance: float  # rad: the turn is over this close to its direction
    max_s: float  # s: a turn is held at most this long
    direction: float | None = None  # rad, world frame: the turn held (None: none)
    since: float = -math.inf  # s, when it was chosen

    def clear(self) -> None:
        self.direction, self.since = None, -math.inf

    def hold(self, now: float, heading: float, chosen: float | None,
             in_place: bool) -> float | None:
        """The direction (rad, world) to turn to at ``now`` (s), facing ``heading`` (rad):
        the turn held, while it lasts; else ``chosen``, held from now on when the driver
        turns in place towards it (``in_place``)."""
        if self.direction is not None:
            over = abs(wrap_angle(self.direction - heading)) <= self.tolerance
            if over or not 0.0 <= now - self.since <= self.max_s:
                self.clear()
            else:
                return self.direction
        if in_place and chosen is not None:
            self.direction, self.since = chosen, now
        return chosen
