"""What the navigation schemas derive from the robot's description (the ``robot:`` parameter
section, :mod:`jde_runtime.robot`), in one place: the planner's inflation, VFF's security
rectangle, its speed guard and its way, and the drivers' speed limits. A schema's own section
holds only margins beyond the body, so changing the robot (a scenario's ``robot:``) changes
all of them together."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from jde_runtime.robot import RobotSpec
from navigation._params import from_mapping
from navigation.follow import FollowParams
from navigation.giveway import GiveWayParams
from navigation.gradient import GradientParams
from navigation.vff import VffParams
from schemas.rectangle import security_sizes


def planner_params(params: Mapping[str, Any], margin: float | None = None) -> GradientParams:
    """Build-Gradient's planner: cells closer than robot.radius + ``inflation_margin`` (or
    ``margin``) m to an occupied cell are impassable."""
    robot = RobotSpec.from_params(params)
    extra = float(params["inflation_margin"] if margin is None else margin)
    return GradientParams.from_params({**params, "robot_radius": robot.radius + extra})


def _speed_limits(params: Mapping[str, Any], robot: RobotSpec) -> dict[str, Any]:
    return {"v_max": min(float(params["v_max"]), robot.max_speed),
            "w_max": min(float(params["w_max"]), robot.max_rotation)}


def follow_params(params: Mapping[str, Any]) -> FollowParams:
    """Follow-Gradient's controller, its top speeds within the robot's."""
    robot = RobotSpec.from_params(params)
    return FollowParams.from_params({**params, **_speed_limits(params, robot)})


def vff_params(params: Mapping[str, Any]) -> VffParams:
    """VFF: the security rectangle (the body plus ``security_front_reach`` ahead,
    ``security_back_reach`` behind and ``security_side_margin`` to the sides), the speed guard
    (the body's radius, braking at most the base's), the way along the attraction (the body's
    width) and the top speeds within the robot's."""
    robot = RobotSpec.from_params(params)
    derived = {
        **security_sizes(params),
        "robot_radius": robot.radius,
        "guard_decel": min(float(params["guard_decel"]), robot.brake),
        "way_half_width": robot.radius + float(params["way_margin"]),
        "security_front_min": robot.radius + float(params["security_front_min_reach"]),
        **_speed_limits(params, robot),
    }
    return VffParams.from_params({**params, **derived})


def give_way_params(params: Mapping[str, Any]) -> GiveWayParams:
    """Give-Way: the robot's radius and accelerations, its top speeds within the robot's."""
    robot = RobotSpec.from_params(params)
    return from_mapping(GiveWayParams, {
        **params, "radius": robot.radius, "accel": robot.accel, "brake": robot.brake,
        "angular_accel": robot.angular_accel, **_speed_limits(params, robot),
        "v_back": min(float(params["v_back"]), robot.max_speed)})
