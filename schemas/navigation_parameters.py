"""The one declaration of each navigation schema's parameters
(:mod:`jde_runtime.config.settings`): type, range with unit, whether a parent may modulate it.
Their values, and what they mean, are in ``schemas/params.yaml``, which the loader checks
against these classes; a schema reads its values through its class (``self.settings``).

Only the goal a parent hands down (and Navigation's two limits the operator sets with it) is
*modulated*: not the safety margins (``security_front_reach=0`` would switch VFF off). The
runtime refuses an activation request that sets anything else, or a value out of range, and
the schema host applies the same check to what it receives.
"""

from __future__ import annotations

from dataclasses import dataclass

from jde_runtime.config.settings import Settings, param

# The goal, as a parent hands it down today: a place and a goal id (a new id is a new goal,
# even at the same place; 0 = none). Kept in this one block for the goal protocol to replace.
GOAL_SPAN = 1.0e6  # m: goals within ±1000 km of the map origin
MAX_GOAL_ID = 1e12  # goal tags (a uuid's first 36 bits plus one, ≤ 2^36): within the float bound


@dataclass(frozen=True)
class GoalId(Settings):
    """The goal a schema works for (its field, its tracks)."""

    goal_id: int = param(0, MAX_GOAL_ID, modulated=True)


@dataclass(frozen=True)
class GoalPlace(GoalId):
    """The goal's place, world frame."""

    goal_x: float = param(-GOAL_SPAN, GOAL_SPAN, "m", modulated=True)
    goal_y: float = param(-GOAL_SPAN, GOAL_SPAN, "m", modulated=True)


@dataclass(frozen=True)
class Scheduled(Settings):
    """What every navigation schema has: its start-up niceness and its period."""

    nice: int = param()
    period: float = param(0.01, 10, "s")


@dataclass(frozen=True)
class MapReader(Settings):
    """What a schema that asks for the map has (Navigation, Build-Gradient)."""

    map_timeout_s: float = param(0.01, 600, "s")  # one reply of the map query


@dataclass(frozen=True)
class DriverInputs(Scheduled, GoalId):
    """What every driver along the field has (schemas/field_driver.py)."""

    realtime_priority: int = param()  # while ACTIVE
    input_timeout_s: float = param(0.001, 3600, "s")  # an older input is not used


@dataclass(frozen=True)
class Steering(DriverInputs):
    """What Follow-Gradient and VFF steer by down the field (navigation/follow.py)."""

    vicinity: int = param(choices=(3, 5), unit="cells")
    lookahead_m: float = param(0, 100, "m")
    lookahead_s: float = param(0, 100, "s")
    v_max: float = param(0, 10, "m/s")
    v_near: float = param(0, 10, "m/s")
    w_max: float = param(0, 20, "rad/s")
    w_gain: float = param(0, 100, "1/s")
    angle_ok: float = param(0, 3.14159, "rad")
    angle_stop: float = param(0, 3.14159, "rad")
    angle_linear: float = param(0, 3.14159, "rad")
    angle_saturate: float = param(0.001, 3.14159, "rad")
    speed_control: bool = param()
    slow_distance: float = param(0, 1000, "m")
    drive_control: bool = param()
    max_dv: float = param(0.001, 10, "m/s")
    max_dw: float = param(0.001, 20, "rad/s")


@dataclass(frozen=True)
class NavigationSettings(Scheduled, GoalPlace, MapReader):
    """The ``navigation:`` section."""

    proximity_threshold: float = param(0.01, 100, "m")
    stuck_timeout_s: float = param(1, 3600, "s", modulated=True)
    stuck_progress: float = param(0, 1000, "m")
    replan_after_s: float = param(0, 1000000000, "s")
    goal_timeout_s: float = param(1, 86400, "s", modulated=True)
    plan_timeout_s: float = param(0.1, 3600, "s")
    planner: str = param()
    drivers: str = param()
    perception: str = param()
    priority: str = param()
    default_driver: str = param()
    trace_dir: str = param()
    settle_s: float = param(0, 3600, "s")
    settle_speed: float = param(0, 10, "m/s")


@dataclass(frozen=True)
class BuildGradientSettings(Scheduled, GoalPlace, MapReader):
    """The ``build-gradient:`` section."""

    inflation_margin: float = param(0, 10, "m")
    obstacle_influence: float = param(0.001, 100, "m")
    obstacle_peak: float = param(0, 100, "m")
    stop_at_start: bool = param()
    stop_margin: float = param(0, 1000, "m")
    seed_radius: float = param(1, 30, "cells")
    route_step: float = param(0.01, 1, "cells")
    replan_margin: float = param(0, 100000, "m")


@dataclass(frozen=True)
class FollowGradientSettings(Steering):
    """The ``follow-gradient:`` section."""

    turn_accel: float = param(0, 100, "m/s²")


@dataclass(frozen=True)
class VffSettings(Steering):
    """The ``vff:`` section."""

    security_front_reach: float = param(0, 100, "m")
    security_back_reach: float = param(0, 100, "m")
    security_side_margin: float = param(0, 100, "m")
    security_front_min_reach: float = param(0, 100, "m")
    ignore_mapped: bool = param()
    contact_margin: float = param(0, 10, "m")
    arc_guard: bool = param()
    arc_margin: float = param(0, 10, "m")
    way_margin: float = param(0, 10, "m")
    way_reach: float = param(0, 100, "m")
    mapped_reach: float = param(0, 100, "m")
    detour: bool = param()
    window: float = param(0.01, 100, "m")
    repulsion_gain: float = param(0, 1000)
    clearance_stop: float = param(0, 100, "m")
    clearance_slow: float = param(0.001, 100, "m")
    v_close: float = param(0, 10, "m/s")
    memory_s: float = param(0, 60, "s")
    memory_cell: float = param(0.001, 10, "m")
    hold_s: float = param(0, 60, "s")
    guard_margin: float = param(0, 10, "m")
    guard_decel: float = param(0.01, 100, "m/s²")
    guard_reaction_s: float = param(0, 10, "s")
    iterate_on_scan: bool = param()


@dataclass(frozen=True)
class ObstaclesSettings(Scheduled, GoalId):
    """The ``obstacles:`` section."""

    persist_s: float = param(0, 3600, "s")
    persist_hits: int = param(1, 1000000, "scans")
    mover_clearance: float = param(0, 10, "m")
    sensed_period_s: float = param(0, 3600, "s")
    fresh_s: float = param(0, 3600, "s")
    fresh_depth: float = param(0, 10, "m")
    gap: float = param(0.001, 10, "m")
    min_points: int = param(1, 100000, "echoes")
    max_extent: float = param(0.001, 100, "m")
    min_radius: float = param(0.001, 10, "m")
    max_radius: float = param(0.001, 10, "m")
    gate: float = param(0.001, 100, "m")
    window_s: float = param(0.01, 60, "s")
    coast_s: float = param(0, 60, "s")
    moving_speed: float = param(0, 100, "m/s")
    min_hits: int = param(1, 100000, "scans")
    moving_distance: float = param(0, 100, "m")
    moving_evidence: int = param(0, 100000, "scans")
    fresh_fraction: float = param(0, 1)
    still_s: float = param(0, 3600, "s")


@dataclass(frozen=True)
class GiveWaySettings(DriverInputs):
    """The ``give-way:`` section."""

    hold_s: float = param(0, 60, "s")
    horizon_s: float = param(0.1, 60, "s")
    standstill_s: float = param(0, 60, "s")
    step_s: float = param(0.01, 10, "s")
    threat_margin: float = param(0, 10, "m")
    min_speed: float = param(0, 10, "m/s")
    keep_margin: float = param(0, 10, "m")
    static_margin: float = param(0, 10, "m")
    v_max: float = param(0.01, 10, "m/s")
    fast_v_max: float = param(0.01, 10, "m/s")
    v_back: float = param(0, 10, "m/s")
    w_max: float = param(0.01, 20, "rad/s")
    clearance_weight: float = param(0, 1000)
    stick: float = param(0, 1000, "m")
    violation_weight: float = param(0, 1000000)
    spread: float = param(0, 10, "m/s")
    turn_spread: float = param(0, 10, "m/s")
    max_spread: float = param(0, 10, "m")
    along_spread: float = param(0, 10, "m/s")
    max_along_spread: float = param(0, 10, "m")
    walking_speed: float = param(0, 20, "m/s")
    fast_margin_s: float = param(0, 10, "s")
    latency_s: float = param(0, 5, "s")


@dataclass(frozen=True)
class RecoverySettings(DriverInputs):
    """The ``recovery:`` section."""

    stall_s: float = param(0.1, 1000000, "s")
    progress: float = param(0.001, 1000, "m")
    attempts: int = param(0, 1000)
    back_off: float = param(0, 10, "m")
    back_speed: float = param(0.01, 10, "m/s")
    back_s: float = param(0.01, 600, "s")
    turn_speed: float = param(0.01, 20, "rad/s")
    turn_tolerance: float = param(0.001, 3.14159, "rad")
    turn_s: float = param(0.01, 600, "s")
    side_turn: float = param(0, 3.14159, "rad")
    guard_margin: float = param(0, 10, "m")
    guard_reaction_s: float = param(0, 10, "s")
    memory_s: float = param(0, 600, "s")
    memory_cell: float = param(0.001, 10, "m")


PARAMETERS: dict[str, type[Settings]] = {
    "navigation": NavigationSettings,
    "build-gradient": BuildGradientSettings,
    "follow-gradient": FollowGradientSettings,
    "vff": VffSettings,
    "obstacles": ObstaclesSettings,
    "give-way": GiveWaySettings,
    "recovery": RecoverySettings,
}
