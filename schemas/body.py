"""What the navigation schemas derive from the robot's description (the ``robot:`` parameter
section, :mod:`jde_runtime.config.robot_body`), in one place: the planner's inflation, VFF's
security
rectangle, its speed guard and its way, and the drivers' speed limits. A schema's own section
holds only margins beyond the body, so changing the robot (a scenario's ``robot:``) changes
all of them together.

The robot's least clearance (``robot.clearance``, m) is the floor of every margin that keeps
room to walls and obstacles: the planner's inflation, VFF's speed guard and stopping arc,
Give-Way's room to the walls. A schema's own margin may be larger, never smaller."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from jde_runtime.config.robot_body import RobotSpec
from navigation._params import from_mapping
from navigation.follow import FollowParams
from navigation.footprint import Footprint
from navigation.gradient import GradientParams
from navigation.virtual_force_field import VffParams
from navigation.yield_planning import GiveWayParams
from schemas.navigation_parameters import (
    BuildGradientSettings,
    FollowGradientSettings,
    GiveWaySettings,
    VffSettings,
)
from schemas.rectangle import security_sizes


def body_footprint(robot: RobotSpec) -> Footprint:
    """The robot's body for the geometry (the disc, or the polygon of robot.footprint)."""
    return Footprint.of(robot.radius, robot.footprint)


def planner_params(params: Mapping[str, Any], margin: float | None = None,
                   reach: float | None = None) -> GradientParams:
    """Build-Gradient's planner: cells closer than ``reach`` (default the body's outer radius:
    room to turn anywhere) + ``inflation_margin`` (or ``margin``; at least robot.clearance) m
    to an occupied cell are impassable."""
    settings, robot = BuildGradientSettings.from_params(params), RobotSpec.from_params(params)
    extra = max(settings.inflation_margin if margin is None else margin, robot.clearance)
    body = robot.outer_radius if reach is None else reach
    return GradientParams.from_params({**dataclasses.asdict(settings),
                                       "robot_radius": body + extra})


def planner_choices(params: Mapping[str, Any]) -> list[GradientParams]:
    """Build-Gradient's planners in the order it tries them, each when the one before closes
    every way (or has the start or the goal inside it): the inflation where space allows (the
    body's outer radius + the larger of ``inflation_margin`` and robot.clearance_open), the
    clutter's floor (outer radius + robot.clearance) and, for a body longer or wider than its
    half width (a polygon), its half width + robot.clearance: a gap the robot passes along
    its heading but could not turn round in (VFF's guard and rectangle, which know the
    polygon, keep it off the sides). A disc has the first two only."""
    settings, robot = BuildGradientSettings.from_params(params), RobotSpec.from_params(params)
    choices = [planner_params(params, max(settings.inflation_margin, robot.clearance_open)),
               planner_params(params, robot.clearance),
               planner_params(params, robot.clearance, robot.half_width)]
    kept = choices[:1]
    for choice in choices[1:]:
        if choice.robot_radius < kept[-1].robot_radius:
            kept.append(choice)
    return kept


def _speed_limits(settings: FollowGradientSettings | VffSettings | GiveWaySettings,
                  robot: RobotSpec) -> dict[str, Any]:
    return {"v_max": min(settings.v_max, robot.max_speed),
            "w_max": min(settings.w_max, robot.max_rotation)}


def follow_params(params: Mapping[str, Any]) -> FollowParams:
    """Follow-Gradient's controller, its top speeds within the robot's."""
    settings, robot = FollowGradientSettings.from_params(params), RobotSpec.from_params(params)
    return FollowParams.from_params({**dataclasses.asdict(settings),
                                     **_speed_limits(settings, robot)})


def vff_params(params: Mapping[str, Any]) -> VffParams:
    """VFF: the security rectangle (the body plus ``security_front_reach`` ahead,
    ``security_back_reach`` behind and ``security_side_margin`` to the sides), the speed guard
    (the body, disc or polygon, braking at most the base's; its margin and the stopping arc's
    at least the robot's least clearance), the way along the attraction (the body's width)
    and the top speeds within the robot's."""
    settings, robot = VffSettings.from_params(params), RobotSpec.from_params(params)
    derived = {
        "guard_margin": max(settings.guard_margin, robot.clearance),
        "arc_margin": max(settings.arc_margin, robot.clearance),
        **security_sizes(params),
        "robot_radius": robot.half_width, "robot_footprint": robot.footprint,
        "guard_decel": min(settings.guard_decel, robot.brake),
        "way_half_width": robot.half_width + settings.way_margin,
        "security_front_min": robot.front + settings.security_front_min_reach,
        **_speed_limits(settings, robot),
    }
    return VffParams.from_params({**dataclasses.asdict(settings), **derived})


def give_way_params(params: Mapping[str, Any]) -> GiveWayParams:
    """Give-Way: the robot's outer radius (a polygon is the circle round it: a mover may come
    from any side) and accelerations, its top speeds within the robot's, its room to the
    walls at least the robot's least clearance."""
    settings, robot = GiveWaySettings.from_params(params), RobotSpec.from_params(params)
    return from_mapping(GiveWayParams, {
        **dataclasses.asdict(settings), "radius": robot.outer_radius,
        "static_margin": max(settings.static_margin, robot.clearance),
        "accel": robot.accel, "brake": robot.brake,
        "angular_accel": robot.angular_accel, **_speed_limits(settings, robot),
        "v_back": min(settings.v_back, robot.max_speed),
        "fast_v_max": min(settings.fast_v_max, robot.max_speed)})
