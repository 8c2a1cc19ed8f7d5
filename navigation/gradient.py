"""Gradient path planner (Konolige's gradient method, as used by Build-Gradient).

distance field = obstacle field + target field:
- obstacle field: ``obstacle_peak`` on the inflated obstacle boundary, falling linearly to
  zero ``obstacle_influence`` metres from it. Cells closer than ``robot_radius`` to an
  occupied cell are impassable (field = inf). Its slope (peak / influence) stays below the
  target field's (1 m/m), so the sum has no local minima.
- target field: interpolated wave from the goal through passable cells (:mod:`wave`),
  value = travelled distance in metres, inf where not reached.
The reference route descends the distance field from the start to the goal (:mod:`route`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import ndimage

from navigation._params import from_mapping
from navigation.grid import Origin, cells_to_world, inside, path_length, world_to_cell
from navigation.route import descend, line_clear
from navigation.wave import march


@dataclass(frozen=True)
class GradientParams:
    """Planner parameters (defaults: the ``build-gradient`` section of params.yaml)."""

    robot_radius: float  # m, 0 = point robot
    obstacle_influence: float  # m
    obstacle_peak: float  # m (field units), < obstacle_influence
    stop_at_start: bool  # stop the wave once it has passed the start
    stop_margin: float  # m past the start's value when stop_at_start
    seed_radius: float  # cells around the goal initialised with the exact distance
    route_step: float  # cells per route descent step

    def __post_init__(self) -> None:
        if self.robot_radius < 0:
            raise ValueError("robot_radius must be >= 0 m")
        if self.obstacle_influence <= 0:
            raise ValueError("obstacle_influence must be > 0 m")
        if not 0 <= self.obstacle_peak < self.obstacle_influence:
            raise ValueError("obstacle_peak must be in [0, obstacle_influence) "
                             "(a steeper obstacle field creates local minima)")
        if self.stop_margin < 0:
            raise ValueError("stop_margin must be >= 0 m")
        if not 1.0 <= self.seed_radius <= 30.0:
            raise ValueError("seed_radius must be in [1, 30] cells")
        if not 0 < self.route_step <= 1.0:
            raise ValueError("route_step must be in (0, 1] cells")

    @classmethod
    def from_params(cls, mapping: Mapping[str, Any]) -> GradientParams:
        """From a ``build-gradient`` params mapping (other keys ignored)."""
        return from_mapping(cls, mapping)


class PlanningError(ValueError):
    """The planner cannot produce a route; ``reason`` is one of protocol.GRADIENT_STATUSES."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class GradientPlan:
    obstacle: np.ndarray  # float32 (H, W), field units (m); obstacle_peak where impassable
    target: np.ndarray  # float32 (H, W), m to the goal, inf where not reached
    field: np.ndarray  # float32 (H, W), obstacle + target, inf where impassable/unreached
    route: np.ndarray  # float64 (N, 2), world x, y in m, from start to goal
    resolution: float  # m per cell
    origin: Origin  # m, world position of cell (0, 0)'s lower-left corner
    start: tuple[float, float]  # m
    goal: tuple[float, float]  # m
    elapsed_s: float  # wall time of plan_gradient
    route_length_m: float
    impassable: np.ndarray  # bool (H, W), cells the robot centre may not enter


def clearance(occupied: np.ndarray, resolution: float, border: bool = False) -> np.ndarray:
    """Distance (m, float64) from each cell centre to the nearest occupied cell's edge
    (negative inside occupied cells; inf when nothing is occupied). ``border``: beyond the
    grid counts as occupied (the simulator's and the laser's world is solid there)."""
    occupied = np.asarray(occupied, bool)
    if border:
        padded = np.pad(occupied, 1, constant_values=True)
        return ((ndimage.distance_transform_edt(~padded) - 0.5) * resolution)[1:-1, 1:-1]
    if not occupied.any():
        return np.full(occupied.shape, math.inf)
    return (ndimage.distance_transform_edt(~occupied) - 0.5) * resolution


def obstacle_field(occupied: np.ndarray, resolution: float,
                   params: GradientParams) -> tuple[np.ndarray, np.ndarray]:
    """(obstacle float32 (H, W), impassable bool (H, W)) for an occupancy grid.

    ``occupied``: bool (H, W), unknown cells already marked occupied by the caller.
    Impassable: clearance < robot_radius. Obstacle value: obstacle_peak · max(0, 1 − d /
    obstacle_influence), d = clearance − robot_radius (m from the inflated boundary);
    obstacle_peak on impassable cells.
    """
    free_distance = clearance(occupied, resolution, border=True) - params.robot_radius
    impassable = free_distance < 0
    ramp = np.clip(1.0 - free_distance / params.obstacle_influence, 0.0, 1.0)
    return (params.obstacle_peak * ramp).astype(np.float32), impassable


def _cell_of(point: tuple[float, float], resolution: float, origin: Origin,
             shape: tuple[int, int], what: str) -> tuple[int, int]:
    x, y = point
    if not (math.isfinite(x) and math.isfinite(y)):
        raise PlanningError(f"{what}_outside_map", f"{what} ({x}, {y}) is not a finite point")
    row, col = world_to_cell(x, y, resolution, origin)
    if not inside(shape, row, col):
        raise PlanningError(f"{what}_outside_map",
                            f"{what} ({x:.2f}, {y:.2f}) m is outside the map "
                            f"({shape[1]}×{shape[0]} cells of {resolution} m)")
    return row, col


def _uv(point: tuple[float, float], resolution: float, origin: Origin) -> tuple[float, float]:
    """World point (m) → cell coordinates (centres at integers)."""
    return ((point[0] - origin[0]) / resolution - 0.5, (point[1] - origin[1]) / resolution - 0.5)


def _seeds(passable: np.ndarray, goal_uv: tuple[float, float],
           radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Cells within ``radius`` cells of the goal in line of sight, with their exact distance
    (cells): the Euclidean start removes the wave's error near a point source."""
    h, w = passable.shape
    gu, gv = goal_uv
    r0, r1 = max(0, math.floor(gv - radius)), min(h - 1, math.ceil(gv + radius))
    c0, c1 = max(0, math.floor(gu - radius)), min(w - 1, math.ceil(gu + radius))
    cells, values = [], []
    for r in range(r0, r1 + 1):
        for c in range(c0, c1 + 1):
            d = math.hypot(c - gu, r - gv)
            if d <= radius and passable[r, c] and line_clear(passable, gu, gv, float(c),
                                                              float(r)):
                cells.append((r, c))
                values.append(d)
    return np.array(cells, np.int64).reshape(-1, 2), np.array(values, np.float64)


def target_field(passable: np.ndarray, resolution: float, origin: Origin,
                 goal_xy: tuple[float, float], params: GradientParams,
                 start_xy: tuple[float, float] | None = None) -> np.ndarray:
    """Travelled distance (m, float32 (H, W), inf where not reached) from ``goal_xy`` through
    ``passable`` cells. With ``params.stop_at_start`` and a start, the wave stops
    ``stop_margin`` m past the start's value. Raises PlanningError for a goal outside the
    map or in an impassable cell."""
    shape = passable.shape
    goal_rc = _cell_of(goal_xy, resolution, origin, shape, "goal")
    if not passable[goal_rc]:
        raise PlanningError("goal_in_obstacle",
                            f"goal ({goal_xy[0]:.2f}, {goal_xy[1]:.2f}) m is in an obstacle "
                            f"or closer than the robot radius ({params.robot_radius} m) to one")
    seeds, values = _seeds(passable, _uv(goal_xy, resolution, origin), params.seed_radius)
    stop = None
    if params.stop_at_start and start_xy is not None:
        stop = world_to_cell(*start_xy, resolution, origin)
        stop = stop if inside(shape, *stop) else None
    cells = march(passable, seeds, values, stop, params.stop_margin / resolution)
    return (cells * resolution).astype(np.float32)


def plan_gradient(occupied: np.ndarray, resolution: float, origin: Origin,
                  start_xy: tuple[float, float], goal_xy: tuple[float, float],
                  params: GradientParams) -> GradientPlan:
    """Distance field and reference route from ``start_xy`` to ``goal_xy`` (world, m).

    ``occupied``: bool (H, W), row 0 at the bottom, unknown cells marked occupied by the
    caller; ``origin``: world (x, y) m of cell (0, 0)'s lower-left corner. Raises
    PlanningError (reason goal_outside_map, start_outside_map, goal_in_obstacle,
    start_in_obstacle or unreachable); never returns a route through an impassable cell.
    """
    began = time.perf_counter()
    occupied = np.asarray(occupied, bool)
    if occupied.ndim != 2 or resolution <= 0:
        raise ValueError("occupied must be a 2-D grid and resolution > 0")
    origin = (float(origin[0]), float(origin[1]))
    _cell_of(goal_xy, resolution, origin, occupied.shape, "goal")
    start_rc = _cell_of(start_xy, resolution, origin, occupied.shape, "start")
    obstacle, impassable = obstacle_field(occupied, resolution, params)
    passable = ~impassable
    if not passable[start_rc]:
        raise PlanningError("start_in_obstacle",
                            f"start ({start_xy[0]:.2f}, {start_xy[1]:.2f}) m is in an obstacle "
                            f"or closer than the robot radius ({params.robot_radius} m) to one")
    target = target_field(passable, resolution, origin, goal_xy, params, start_xy)
    if not math.isfinite(target[start_rc]):
        raise PlanningError("unreachable",
                            f"goal ({goal_xy[0]:.2f}, {goal_xy[1]:.2f}) m cannot be reached from "
                            f"({start_xy[0]:.2f}, {start_xy[1]:.2f}) m")
    field = np.where(passable, target + obstacle, np.float32(np.inf)).astype(np.float32)
    route_uv = descend(field, target / resolution, passable, _uv(start_xy, resolution, origin),
                       _uv(goal_xy, resolution, origin), params.seed_radius, params.route_step)
    if route_uv is None:
        raise PlanningError("unreachable", "the field has no descent from the start")
    route = cells_to_world(route_uv, resolution, origin)
    route[0] = start_xy
    route[-1] = goal_xy
    obstacle[impassable] = params.obstacle_peak
    return GradientPlan(obstacle=obstacle, target=target, field=field, route=route,
                        resolution=float(resolution), origin=origin,
                        start=(float(start_xy[0]), float(start_xy[1])),
                        goal=(float(goal_xy[0]), float(goal_xy[1])),
                        elapsed_s=time.perf_counter() - began,
                        route_length_m=path_length(route), impassable=impassable)


def warm_up() -> float:
    """Compile (or load from numba's cache) the planner kernels on a tiny grid; returns the
    wall time it took (s), so callers can report it apart from the planning time."""
    began = time.perf_counter()
    params = GradientParams(robot_radius=0.0, obstacle_influence=1.0, obstacle_peak=0.5,
                            stop_at_start=False, stop_margin=0.0, seed_radius=2.0,
                            route_step=0.5)
    occupied = np.zeros((8, 8), bool)
    occupied[4, 1:6] = True
    plan_gradient(occupied, 1.0, (0.0, 0.0), (1.5, 1.5), (2.5, 6.5), params)
    return time.perf_counter() - began
