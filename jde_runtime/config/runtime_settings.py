"""The framework's own parameter declarations (:mod:`jde_runtime.config.settings`): the
runtime's node, and those every node may have. The robot's body is declared once, in
:mod:`jde_runtime.config.robot_body`; every node sees it as ``robot.<key>``."""

from __future__ import annotations

from dataclasses import dataclass

from jde_runtime.config.settings import Settings, param


@dataclass(frozen=True)
class EveryNode(Settings):
    """Names any node may have, with the range a node's own declaration inherits when it
    gives none: the framework's period grid needs a sane period from any schema, a niceness
    (a schema's start-up ``nice``) is a Unix one, a real-time priority a Linux SCHED_FIFO one
    (0 = the normal policy)."""

    period: float = param(0.001, 3600, "s")
    nice: int = param(0, 19)
    realtime_priority: int = param(0, 99)


@dataclass(frozen=True)
class LockstepParty(Settings):
    """What both sides of lockstep (jde_runtime.core.lockstep) declare: the runtime, which
    schedules every iteration, and the simulator, which steps only as far as it grants."""

    lockstep_wait_s: float = param(
        0.05, 3600, "s", doc="--lockstep: wall time waited for the other side (the runtime: an "
        "iteration, then the schema is STALE; the simulator: a grant, then it goes on alone)")


@dataclass(frozen=True)
class RuntimeSettings(LockstepParty):
    """The ``runtime:`` section (jde_runtime/config/params.yaml)."""

    dead_after_s: float = param(
        0.01, 60, "s", doc="longest wait for a describe reply (no token: dead at once)")
    arbitration_timeout_s: float = param(
        0.01, 60, "s", doc="wall time a parent may take to arbitrate; silent, the old winner stays")
    stale_periods: float = param(1, 1000, "periods",
                                 doc="periods of schema time an awake schema may be silent ...")
    stale_min_wall_s: float = param(0.01, 3600, "s", doc="... and wall time, before it is STALE")
    stale_check_s: float = param(0.01, 60, "s",
                                 doc="wall time between two checks for STALE schemas")
    lease_periods: float = param(
        1, 1000, "periods", doc="the motor owner's command lease, in its periods of schema time")
    tree_queries_per_s: float = param(
        1, 100000, "1/s", doc="tree queries answered a second per role's lane; more dropped")
    realtime_priority: int = param(
        doc="SCHED_FIFO priority of every thread (0 = the normal policy)")
