"""The simulator's own control messages: reset / reconfigure requests and replies, mover specs
and statistics. Keys come from :class:`jde_runtime.wire.keys.Keys` (``sim_control``,
``sim_stats``). Units: metres, radians, seconds."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jde_runtime.wire.codec import COORD, COUNT, STAMP, Message, checked_field, unpack_array


@dataclass(frozen=True)
class MoverSpec(Message):
    name: str = ""
    shape: str = checked_field("circle", choices=["circle", "box"])
    # m: [radius] or [length, width]
    size: list[float] = checked_field([0.3], max_len=2, low=0.0, high=100.0)
    path: list[list[float]] = checked_field([], max_len=1000, **COORD)  # [[x, y], ...] m
    speed: float = checked_field(0.5, low=0.0, high=20.0)  # m/s
    loop: bool = True


@dataclass(frozen=True)
class MoverStates(Message):
    """The moving obstacles now (key ``movers``), for viewers and recordings (the laser
    sees them anyway)."""

    stamp: float = checked_field(0.0, **STAMP)
    names: list[str] = checked_field([], max_len=256)
    shapes: list[str] = checked_field([], max_len=256)  # "circle" or "box", one per mover
    # <f4 N×5: x m, y m, heading rad, size[0] m (radius or length), size[1] m (width or 0)
    poses: bytes = checked_field(b"", max_len=256 * 20)

    def poses_array(self) -> np.ndarray:
        return unpack_array(self.poses, (len(self.poses) // 20, 5))

    def check(self) -> None:
        if len(self.poses) % 20:
            raise ValueError(f"poses of {len(self.poses)} bytes are not N×5 float32")


@dataclass(frozen=True)
class SimReset(Message):
    """Reset or reconfigure the simulator without restarting it."""

    map: str = ""  # map YAML path or shipped map name; "" = keep the current map
    # The map served to the planner (map queries) when it is not the world's: "" = the world's
    # map. The world's obstacles beyond it are then seen only by the laser.
    known_map: str = ""
    # [x m, y m, theta rad]; [] = the map's default start. Bounded so no arithmetic on it
    # overflows; the simulator refuses a pose outside the map with a clear error.
    pose: list[float] = checked_field([], max_len=3, **COORD)
    movers: list[MoverSpec] = checked_field([], max_len=256)
    intruder: list[float] = checked_field([], max_len=3, **COORD)  # as pose; [] = none
    paused: bool = False  # stay at t = 0 until a SimResume (an operator acts at a known instant)


@dataclass(frozen=True)
class SimResume(Message):
    """End the pause of a ``SimReset(paused=True)``; refused unless ``run`` is the current."""

    run: int = checked_field(**COUNT)


@dataclass(frozen=True)
class SimReply(Message):
    ok: bool
    error: str = checked_field("", max_len=1000)
    run: int = checked_field(0, **COUNT)
    map_version: int = checked_field(0, **COUNT)


@dataclass(frozen=True)
class SimStats(Message):
    stamp: float = checked_field(0.0, **STAMP)
    rate: float = checked_field(0.0, low=0.0, high=1e6)  # sim s per wall s, last second
    steps: int = checked_field(0, **COUNT)
    # ms, scan publication → command reaching the simulator
    command_latency_p50_ms: float = checked_field(0.0, low=0.0, high=1e9)
    command_latency_p99_ms: float = checked_field(0.0, low=0.0, high=1e9)
    command_latency_samples: int = checked_field(0, **COUNT)
