"""The runtime's answer to tree queries: every schema's state, the motors and the owners."""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable

import zenoh

from jde_runtime.core.hierarchy import Hierarchy
from jde_runtime.core.motor_lease import MotorLease
from jde_runtime.security.ownership import Ownership
from jde_runtime.transport.query_budget import QueryBudget
from jde_runtime.wire.runtime_messages import SchemaInfo, TreeReply


def tree_reply(hierarchy: Hierarchy, ownership: Ownership, dropped: int,
               lease: MotorLease) -> TreeReply:
    """The tree as the worker knows it now (with the driver's command lease, if any)."""
    infos = []
    for r in sorted(hierarchy.schemas.values(), key=lambda r: r.name):
        process = ownership.schemas.get(r.name)
        infos.append(SchemaInfo(
            name=r.name, kind=r.kind.value, state=r.state.value, parent=r.parent or "",
            period=r.period, alive=r.alive, iterations=r.iterations,
            last_iteration_stamp=r.last_stamp, last_iteration_wall=r.last_wall,
            last_duration_s=r.last_duration, params=r.params,
            preconditions=r.preconditions, stale=r.stale, restarts=r.restarts,
            zid=process.zid if process else "", pid=process.pid if process else 0,
            host=process.host if process else ""))
    held = hierarchy.held_by() or lease.held()
    return TreeReply(schemas=infos, motor_owner=hierarchy.motor_owner() or "",
                     dropped_messages=dropped, motors_held=held,
                     owners=ownership.service_owners(), refused=ownership.total)


class TreeAnswers:
    """Tree queries answered in batches: a Zenoh callback only parks a query (and asks the
    worker once for all the queries parked until it runs); the worker builds one reply for
    the whole batch, or reuses the last one while it is fresh (``fresh_s``: at most 50 builds
    a second) and no state changed. A flood of queries costs the worker one build per pass
    instead of one per query (16 k queries in 5 s left it unresponsive for 10-30 s)."""

    def __init__(self, key: str, fresh_s: float = 0.02,
                 budget: QueryBudget | None = None) -> None:
        self._key = key
        self._budget = budget  # per-role rate limits (jde_runtime/transport/query_budget.py)
        self._fresh_s = fresh_s  # s wall a reply is reused while no state changed
        self._lock = threading.Lock()
        self._parked: list[zenoh.Query] = []
        self._cached = b""
        self._built = -float("inf")

    def park(self, query: zenoh.Query) -> bool:
        """Keep ``query`` for the next batch; True when the worker must be asked for one.
        A query over its role's budget is dropped now."""
        if self._budget is not None:
            lane = str(query.key_expr)[len(self._key) + 1:]
            if not self._budget.admit(lane):
                query.drop()
                return False
        with self._lock:
            self._parked.append(query)
            return len(self._parked) == 1

    def changed(self) -> None:
        """A state changed: the next batch builds afresh."""
        self._built = -float("inf")

    def answer(self, build: Callable[[], bytes]) -> None:
        """Reply to every parked query (worker thread)."""
        with self._lock:
            batch, self._parked = self._parked, []
        if not batch:
            return
        now = time.monotonic()
        if now - self._built > self._fresh_s:
            self._cached, self._built = build(), now
        for query in batch:
            asked = str(query.key_expr)  # a role's lane is answered on that lane
            with contextlib.suppress(zenoh.ZError):  # its asker gave up meanwhile
                query.reply(asked if "*" not in asked else self._key, self._cached)
            # Ends the query now: a querier waiting for all replies would otherwise wait for
            # its timeout.
            query.drop()
