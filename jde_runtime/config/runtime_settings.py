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
class RuntimeSettings(Settings):
    """The ``runtime:`` section (jde_runtime/config/params.yaml)."""

    dead_after_s: float = param(0.01, 60, "s")
    arbitration_timeout_s: float = param(0.01, 60, "s")
    stale_periods: float = param(1, 1000, "periods")
    stale_min_wall_s: float = param(0.01, 3600, "s")
    stale_check_s: float = param(0.01, 60, "s")
    lease_periods: float = param(1, 1000, "periods")
    lockstep_wait_s: float = param(0.05, 3600, "s")
    tree_queries_per_s: float = param(1, 100000, "1/s")
    realtime_priority: int = param()
