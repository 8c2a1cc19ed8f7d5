"""The one description of the robot's body: its size, top speeds and accelerations.

It is the ``robot:`` section of the parameters (``jde_runtime/config/params.yaml``), which every
node
also sees as ``robot.<key>`` entries of its own parameters (:func:`jde_runtime.config.params.
node_params`), so ``--param robot.radius=0.22`` or a ``--params`` file changes it for one
process and a scenario file's ``robot:`` for the whole stack. The simulator builds its body
from it; the schemas derive what depends on it (the planner's inflation, VFF's security
rectangle and speed guard, speed limits, the least clearance). The body is a disc of
``radius``, or, when ``footprint`` lists the corners of a convex polygon (m, robot frame: x
ahead, y to the left, the centre of rotation and the laser at the origin), that polygon.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from jde_runtime.config.settings import Settings, param

ROBOT_NODE = "robot"
PREFIX = ROBOT_NODE + "."


@dataclass(frozen=True)
class RobotSpec(Settings):
    """The ``robot:`` section, declared once (its values and their meaning: the YAML)."""

    radius: float = param(0.01, 5, "m")  # the body is a disc
    max_speed: float = param(0.01, 20, "m/s")  # |V| limit
    max_rotation: float = param(0.01, 50, "rad/s")  # |W| limit
    accel: float = param(0.01, 100, "m/s²")  # forward acceleration the motors give
    brake: float = param(0.01, 100, "m/s²")  # forward deceleration
    angular_accel: float = param(0.01, 500, "rad/s²")
    # the least room kept to walls and obstacles, in clutter (the planner's inflation and
    # the drivers keep it; a run below it is a near miss in jde-eval's summary) ...
    clearance: float = param(0.001, 1, "m")
    clearance_open: float = param(0.001, 2, "m")  # ... and where space allows
    # The body's corners, a convex polygon around the origin (() = the disc of ``radius``).
    footprint: tuple[tuple[float, float], ...] | list[list[float]] = param(unit="m")

    def __post_init__(self) -> None:
        object.__setattr__(self, "footprint", _polygon(self.footprint))
        for item in dataclasses.fields(self):
            value = getattr(self, item.name)
            if item.name == "footprint":
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value <= 0:
                raise ValueError(f"robot.{item.name} must be a number > 0, got {value!r}")

    @property
    def outer_radius(self) -> float:
        """m, the circle round the body (the room it sweeps turning in place)."""
        if not self.footprint:
            return self.radius
        return max(math.hypot(x, y) for x, y in self.footprint)

    @property
    def front(self) -> float:
        """m from the centre to the body's front."""
        return max((x for x, _ in self.footprint), default=self.radius)

    @property
    def back(self) -> float:
        """m from the centre to the body's back."""
        return -min((x for x, _ in self.footprint), default=-self.radius)

    @property
    def half_width(self) -> float:
        """m from the centre to the body's farther side: what a gap must leave room for on
        each side of a robot driving through it along its heading."""
        return max((abs(y) for _, y in self.footprint), default=self.radius)

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        return tuple(item.name for item in dataclasses.fields(cls))

    @classmethod
    def from_section(cls, section: Mapping[str, Any]) -> RobotSpec:
        """From a whole ``robot:`` section (a missing or unknown key is an error)."""
        unknown = sorted(set(section) - set(cls.keys()))
        if unknown:
            raise ValueError(f"unknown robot key(s) {', '.join(unknown)} "
                             f"(known: {', '.join(cls.keys())})")
        missing = sorted(set(cls.keys()) - set(section))
        if missing:
            raise ValueError(f"missing robot key(s) {', '.join(missing)}")
        return cls(**{key: float(value) if isinstance(value, int) and not isinstance(
            value, bool) else value for key, value in section.items()})

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> RobotSpec:
        """From a node's parameters (their ``robot.<key>`` entries)."""
        return cls.from_section({key[len(PREFIX):]: value for key, value in params.items()
                                 if key.startswith(PREFIX)})


def prefixed(section: Mapping[str, Any]) -> dict[str, Any]:
    """``{"radius": 0.2}`` → ``{"robot.radius": 0.2}``."""
    return {PREFIX + key: value for key, value in section.items()}


def overrides(section: Mapping[str, Any]) -> list[str]:
    """``--param`` values (``robot.radius=0.2``) that give every node this robot."""
    return [f"{PREFIX}{key}={value!r}" for key, value in section.items()]


def _polygon(corners: Any) -> tuple[tuple[float, float], ...]:
    """``corners`` as a counter-clockwise tuple of (x, y), or ValueError: at least three
    finite corners of a convex polygon with the origin strictly inside."""
    where = "robot.footprint must be [] or a list of [x, y] corners (m)"
    if not isinstance(corners, (list, tuple)):
        raise ValueError(f"{where}, got {corners!r}")
    points = []
    for corner in corners:
        if not isinstance(corner, (list, tuple)) or len(corner) != 2 or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in corner):
            raise ValueError(f"{where}, got the corner {corner!r}")
        points.append((float(corner[0]), float(corner[1])))
    if not points:
        return ()
    if len(points) < 3:
        raise ValueError(f"{where}: at least 3 corners, got {len(points)}")
    turns = [(bx - ax) * (cy - by) - (by - ay) * (cx - bx) for (ax, ay), (bx, by), (cx, cy)
             in zip(points, points[1:] + points[:1], points[2:] + points[:2], strict=True)]
    if not (all(t > 0 for t in turns) or all(t < 0 for t in turns)):
        raise ValueError("robot.footprint must be a convex polygon, its corners in order")
    if turns[0] < 0:
        points.reverse()
    # The origin (centre of rotation, laser) left of every counter-clockwise edge.
    if not all((bx - ax) * -ay - (by - ay) * -ax > 0
               for (ax, ay), (bx, by) in zip(points, points[1:] + points[:1], strict=True)):
        raise ValueError("robot.footprint must have the robot's centre (0, 0) inside")
    return tuple(points)
