"""Lockstep: the runtime schedules every iteration and the simulator steps only past instants
whose iterations are over (the model: CARLA's synchronous mode, Gazebo's lockstep).
Transport-free; :mod:`jde_runtime.transport.runtime_service` puts it on Zenoh.

The protocol, per simulator run:

* the simulator steps while its time is below the latest :class:`~jde_runtime.wire.runtime_messages.
  StepGrant`'s ``until`` (or freely with ``free``); there (and at the start of every run) it
  holds and says so with a ``Clock(held=True)``;
* at a held instant ``h`` the runtime asks the due schemas to iterate at ``h``
  (:class:`~jde_runtime.wire.runtime_messages.IterateNow`): every awake schema whose grid instant
  has
  come, and every schema woken (or back from STALE) since the last instant, which iterates at
  once as it would on a free-running clock. It asks them in ROUNDS, one depth of the
  hierarchy at a time (parents first), and at one depth each perceptive schema in a round of
  its own before the others together (:func:`_round_of`): the schemas of a round iterate
  side by side on what the rounds before them decided and published; each answers
  :class:`~jde_runtime.wire.runtime_messages.IterationDone`
  after its report, requests and motor command. The runtime keeps back what a round's
  schemas say until every one of them has answered, then handles it schema by schema in a
  fixed order (wake order), so the result does not depend on which answered first, and a run
  is the same every time. Only then is the next round asked, so a child sees every state
  change and output of its parent's iteration;
* when nobody is due at ``h`` any more the runtime grants up to the next instant on which
  some awake schema is due (free when none is awake).

A schema that does not answer within ``wait_s`` wall seconds is given up on (the runtime
marks it STALE, so the hierarchy holds the robot as for any hung schema) and the world goes
on; while STALE it is still asked at its instants, without waiting, and its first report
brings it back. A wake that happens while the world runs (an operator's goal) asks the
simulator to hold at once, at whatever instant it is then.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

from jde_runtime.core.hierarchy import Hierarchy, SchemaRecord
from jde_runtime.core.period_grid import next_instant, usable_period
from jde_runtime.core.states import SchemaKind

EPS = 1e-6  # s sim: instants this close are the same instant
MAX_PER_INSTANT = 3  # iterations of one schema at one instant (woken again at once, say)

Order = Callable[[str, int, float], None]  # (schema, run, stamp): iterate now
Grant = Callable[[int, "float | None"], None]  # (run, until; None = free)
GiveUp = Callable[[str, str], None]  # (schema, why): it did not answer in time
Replay = Callable[[Any], None]  # handle an event kept back during a round


class Lockstep:
    """The runtime's side of lockstep. Not thread-safe: call it from the runtime's worker."""

    def __init__(self, hierarchy: Hierarchy, order: Order, grant: Grant, give_up: GiveUp,
                 wait_s: float, clock: Callable[[], float] = time.monotonic,
                 replay: Replay | None = None) -> None:
        self.hierarchy = hierarchy
        self._replay = replay
        self._order = order
        self._grant = grant
        self._give_up = give_up
        self.wait_s = float(wait_s)
        self._clock = clock
        self.run: int | None = None  # the simulator run being scheduled
        self.last_stamp = 0.0  # s sim, the latest clock heard
        self.held: float | None = None  # the instant the simulator holds at, while scheduling
        self.granted: float | None = None  # until of the last grant of this run (inf = free)
        self.round: list[str] = []  # the schemas asked at this instant, in handling order
        self._answered: set[str] = set()  # those of them whose IterationDone came
        self._kept: dict[str, list[Any]] = {}  # what they said meanwhile, by schema
        self._deadline = 0.0
        self._due: dict[str, float | None] = {}  # awake schema → next instant (None = at once)
        self._seen: dict[str, int] = {}  # awake, fresh schema → its woken_order when seen
        self._count: dict[str, int] = {}  # iterations at the held instant
        self._stale_next: dict[str, float] = {}  # STALE schema → its next instant
        self.given_up = 0

    # --- what the runtime hears ---------------------------------------------------------------
    def clock(self, run: int, stamp: float, held: bool) -> None:
        """A clock of the simulator (only held ones and a run's first matter)."""
        if run != self.run or stamp < self.last_stamp - EPS:
            # A new simulation (a reset, or a restarted simulator whose run count began
            # again): every awake schema iterates at once (at its first instant).
            self._end_round()
            self.run, self.granted, self.held = run, None, None
            self._due = dict.fromkeys(self._due)
            self._stale_next.clear()
            self.last_stamp = stamp
        self.last_stamp = max(stamp, self.last_stamp)
        if held:
            if self.held is not None and abs(stamp - self.held) < EPS:
                return  # the same hold, said twice
            if self.granted is None or stamp >= self.granted - EPS:
                self.held, self._count = stamp, {}
            else:  # it holds short of our grant (it cannot have heard it): say it again
                self._grant(run, None if math.isinf(self.granted) else self.granted)
        self.update()

    def done(self, name: str, run: int, stamp: float, iterated: bool, next_stamp: float) -> None:
        """A schema's IterationDone."""
        if (name not in self.round or name in self._answered or run != self.run
                or self.held is None or abs(stamp - self.held) > EPS):
            return  # late (its wait was given up) or unasked: the hierarchy heard its report
        self._answered.add(name)
        self._count[name] = self._count.get(name, 0) + 1
        if name in self._due:
            self._due[name] = next_stamp if iterated and next_stamp > stamp else (
                next_instant(stamp, self._period(name)))
        if len(self._answered) == len(self.round):
            self._end_round()
            self.update()

    def holds_back(self, name: str) -> bool:
        """Whether what ``name`` says now waits for the end of its round (keep it)."""
        return len(self.round) > 1 and name in self.round

    def keep(self, name: str, event: Any) -> None:
        self._kept.setdefault(name, []).append(event)

    def _end_round(self) -> None:
        """Handle what the round's schemas said, schema by schema in the round's order."""
        kept, members = self._kept, self.round
        self.round, self._answered, self._kept = [], set(), {}
        for name in members:
            for event in kept.get(name, ()):
                if self._replay is not None:
                    self._replay(event)

    def check(self) -> None:
        """The bounded wait: call regularly. A schema silent past its deadline is given up."""
        if not self.round or self._clock() < self._deadline:
            return
        silent = [name for name in self.round if name not in self._answered]
        self._end_round()
        for name in silent:
            self.given_up += 1
            self._count[name] = MAX_PER_INSTANT
            if self.held is not None:  # asked again at its next instant, not now
                self._stale_next[name] = next_instant(self.held, self._period(name))
                if name in self._due:
                    self._due[name] = self._stale_next[name]
            self._give_up(name, f"no iteration within {self.wait_s:g} s wall (lockstep): "
                                "the world goes on without it")
        self.update()

    # --- deciding -------------------------------------------------------------------------
    def update(self) -> None:
        """Ask the next due schema, or grant the world its next stretch (after any event)."""
        self._sync()
        if self.run is None:
            return
        if self.held is None:
            # The world runs; a schema due at once (woken by an operator) stops it now.
            if (self.granted is not None and any(due is None for due in self._due.values())
                    and self.granted > self.last_stamp + EPS):
                self.granted = self.last_stamp
                self._grant(self.run, self.last_stamp)
            return
        if self.round:
            return
        here = self.held
        for name in self._stale_due(here):  # asked, not awaited: its answer brings it back
            self._order(name, self.run, here)
        due = [name for name, at in self._due.items()
               if (at is None or at <= here + EPS) and self._count.get(name, 0) < MAX_PER_INSTANT]
        if due:
            ranks = {name: self._rank(name) for name in due}
            first = min(_round_of(rank) for rank in ranks.values())
            self.round = sorted((name for name in due if _round_of(ranks[name]) == first),
                                key=ranks.__getitem__)
            self._deadline = self._clock() + self.wait_s
            for name in self.round:
                self._order(name, self.run, here)
            return
        ahead = [at for at in (*self._due.values(), *self._stale_next.values())
                 if at is not None and at > here + EPS]
        until = min(ahead) if ahead else None
        self.held = None
        self.granted = math.inf if until is None else until
        self._grant(self.run, until)

    def _sync(self) -> None:
        """Follow the hierarchy: who is awake (and fresh), who was woken since last time."""
        awake = {r.name: r for r in self.hierarchy.schemas.values()
                 if r.alive and r.awake and not r.stale}
        for name in [name for name in self._due if name not in awake]:
            del self._due[name]
            self._seen.pop(name, None)
        for name, record in awake.items():
            if self._seen.get(name) != record.woken_order:
                self._seen[name] = record.woken_order
                self._due[name] = None

    def _stale_due(self, here: float) -> list[str]:
        """STALE schemas whose instant has come: asked without waiting."""
        stale = {r.name for r in self.hierarchy.schemas.values()
                 if r.alive and r.awake and r.stale}
        for name in [name for name in self._stale_next if name not in stale]:
            del self._stale_next[name]
        due = sorted(name for name in stale if self._stale_next.get(name, -1.0) <= here + EPS)
        for name in due:
            self._stale_next[name] = next_instant(here, self._period(name))
        return due

    def _period(self, name: str) -> float:
        record = self.hierarchy.schemas.get(name)
        if record is None:
            return usable_period(None)
        return usable_period(record.params.get("period", record.period))

    def _rank(self, name: str) -> tuple[int, int, int]:
        """Parents before children; at one depth the perceptive schemas first, then the
        others; then the order they were woken in."""
        record = self.hierarchy.schemas[name]
        depth, parent = 0, record.parent
        while parent:
            depth += 1
            above: SchemaRecord | None = self.hierarchy.schemas.get(parent)
            parent = above.parent if above is not None and depth < 64 else None
        return depth, 0 if record.kind is SchemaKind.PERCEPTIVE else 1, record.woken_order


def _round_of(rank: tuple[int, int, int]) -> tuple[int, ...]:
    """The round of a schema of this rank: each perceptive schema alone, the others of its
    depth together. A schema reads what its siblings published; of two iterating side by
    side, whether one has the other's output of this instant is a race of delivery, so a
    driver would act on this instant's stimuli or the last one's as the load has it. Alone in
    its round, a perceptive schema's output has arrived before anyone later is asked (it
    answers after publishing, over the same links): the drivers act on this instant's
    perception, a perceptive schema on the ones woken before it, every time."""
    return rank if rank[1] == 0 else rank[:2]
