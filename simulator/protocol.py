"""The simulator's own control messages: reset / reconfigure requests and replies, mover specs
and statistics. Keys come from :class:`jde_runtime.protocol.Keys` (``sim_control``,
``sim_stats``). Units: metres, radians, seconds."""

from __future__ import annotations

from dataclasses import dataclass

from jde_runtime.wire import Message, checked_field


@dataclass(frozen=True)
class MoverSpec(Message):
    name: str = ""
    shape: str = checked_field("circle", choices=["circle", "box"])
    size: list[float] = checked_field([0.3], max_len=2)  # m: [radius] or [length, width]
    path: list[list[float]] = checked_field([], max_len=1000)  # [[x, y], ...] m
    speed: float = checked_field(0.5, low=0.0, high=20.0)  # m/s
    loop: bool = True


@dataclass(frozen=True)
class SimReset(Message):
    """Reset or reconfigure the simulator without restarting it."""

    map: str = ""  # map YAML path or shipped map name; "" = keep the current map
    pose: list[float] = checked_field([], max_len=3)  # [x, y, theta]; [] = map default
    movers: list[MoverSpec] = checked_field([], max_len=256)
    intruder: list[float] = checked_field([], max_len=3)  # [x, y, theta]; [] = none
    paused: bool = False  # stay at t = 0 until a SimResume (an operator acts at a known instant)


@dataclass(frozen=True)
class SimResume(Message):
    """End the pause of a ``SimReset(paused=True)``; refused unless ``run`` is the current."""

    run: int = checked_field(low=0)


@dataclass(frozen=True)
class SimReply(Message):
    ok: bool
    error: str = checked_field("", max_len=1000)
    run: int = 0
    map_version: int = 0


@dataclass(frozen=True)
class SimStats(Message):
    stamp: float = 0.0
    rate: float = 0.0  # sim seconds per wall second over the last second
    steps: int = 0
    command_latency_p50_ms: float = 0.0  # scan publication → command reaching the simulator
    command_latency_p99_ms: float = 0.0
    command_latency_samples: int = 0
