"""VFF's security rectangle in the robot description's terms
(:mod:`jde_runtime.config.robot_body`): the body (a polygon's box) plus
``security_front_reach`` ahead, ``security_back_reach`` behind and ``security_side_margin``
to each side. Kept apart from :mod:`schemas.body` so that a viewer
draws it from VFF's described parameters without loading the navigation algorithms."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from jde_runtime.config.params import node_params
from jde_runtime.config.robot_body import ROBOT_NODE, RobotSpec, prefixed


def described_robot(params: Mapping[str, Any]) -> RobotSpec:
    """The robot of a schema's parameters (its ``robot.*`` entries: the disc, or the polygon
    of ``robot.footprint``), the shipped robot's values for what they lack; ValueError or
    KeyError when they do not describe one."""
    return RobotSpec.from_params({**prefixed(node_params(ROBOT_NODE)), **params})


def security_sizes(params: Mapping[str, Any]) -> dict[str, float]:
    """``security_front``, ``security_back`` and ``security_half_width``: m from the robot's
    centre, from VFF's parameters (its reaches and the ``robot.*`` entries, as its describe
    reply gives them: the shipped robot's stand in for what the parameters lack)."""
    robot = described_robot(params)
    return {"security_front": robot.front + float(params["security_front_reach"]),
            "security_back": robot.back + float(params["security_back_reach"]),
            "security_half_width": robot.half_width + float(params["security_side_margin"])}
