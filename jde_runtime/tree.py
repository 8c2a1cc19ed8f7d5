"""The runtime's answer to a tree query: every schema's state, the motors and the owners."""

from __future__ import annotations

from jde_runtime.hierarchy import Hierarchy
from jde_runtime.motor_lease import MotorLease
from jde_runtime.ownership import Ownership
from jde_runtime.protocol import SchemaInfo, TreeReply


def tree_reply(hierarchy: Hierarchy, ownership: Ownership, dropped: int,
               lease: MotorLease | None) -> TreeReply:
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
    held = hierarchy.held_by() or (lease.held() if lease is not None else "")
    return TreeReply(schemas=infos, motor_owner=hierarchy.motor_owner() or "",
                     dropped_messages=dropped, motors_held=held,
                     owners=ownership.service_owners(), refused=ownership.total)
