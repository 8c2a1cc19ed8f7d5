"""Incremental replanning: the distance field of one goal kept up to date as obstacles the
laser found (not in the map) appear and clear, without rebuilding it.

When cells become occupied or free:

* the clearance (distance to the nearest occupied cell), hence the obstacle field and the
  impassable cells, changes only within robot radius + obstacle influence of them: it is
  recomputed on a window round the changed cells (padded by that much again, so distances
  inside the window are exact where they matter);
* the target field changes only where its value is at least ``v_min``, the lowest value
  next to a cell whose passability flipped: a wave reaches cells in the order of their
  values, so nothing nearer the goal than ``v_min`` went through the flipped cells. Those
  cells are kept; the wave is restarted from the kept cells on their boundary and run until
  it is ``stop_margin`` past the robot. Near the robot (where the laser finds obstacles) that
  is a thin band of the map, not the whole of it.

The result is what :func:`navigation.gradient.plan_gradient` would give on the map with the
sensed cells added, except beyond ``stop_margin`` past the robot, where cells stay unreached
(inf) after an update.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from navigation.gradient import GradientParams, PlanningError, _uv, clearance
from navigation.grid import Origin, cells_to_world, inside, world_to_cell
from navigation.route import descend
from navigation.wave import BUCKET, N_BUCKETS, march


@dataclass
class FieldState:
    """One goal's field and what it was built from. Arrays row 0 at the bottom."""

    static: np.ndarray  # bool (H, W): the map's occupied (and unknown) cells
    sensed: np.ndarray  # bool (H, W): cells the laser found occupied (not in the map)
    distance: np.ndarray  # float64 (H, W), m to the nearest occupied cell's edge
    obstacle: np.ndarray  # float32 (H, W), field units
    impassable: np.ndarray  # bool (H, W)
    target: np.ndarray  # float32 (H, W), m to the goal, inf where not reached
    field: np.ndarray  # float32 (H, W), target + obstacle, inf where impassable/unreached
    resolution: float
    origin: Origin
    goal: tuple[float, float]
    params: GradientParams

    @classmethod
    def build(cls, static: np.ndarray, target: np.ndarray, resolution: float, origin: Origin,
              goal: tuple[float, float], params: GradientParams) -> FieldState:
        """From a plan's target field (m) on the map ``static``."""
        static = np.asarray(static, bool)
        distance = clearance(static, resolution, border=True)
        obstacle, impassable = _obstacle(distance, params)
        target = np.where(impassable, np.float32(np.inf), target).astype(np.float32)
        field = np.where(impassable, np.float32(np.inf), target + obstacle).astype(np.float32)
        return cls(static, np.zeros_like(static), distance, obstacle, impassable, target,
                   field, float(resolution), (float(origin[0]), float(origin[1])),
                   (float(goal[0]), float(goal[1])), params)

    def update(self, sensed: np.ndarray, robot_xy: tuple[float, float],
               stop_margin: float) -> bool:
        """Take ``sensed`` (bool (H, W)) as the laser's occupied cells; True when the field
        changed. ``stop_margin``: m past the robot's value the wave is run."""
        sensed = np.asarray(sensed, bool)
        changed = sensed ^ self.sensed
        if not changed.any():
            return False
        self.sensed = sensed.copy()
        params, res = self.params, self.resolution
        reach = math.ceil((params.robot_radius + params.obstacle_influence) / res) + 2
        rows, cols = np.nonzero(changed)
        h, w = sensed.shape
        inner = (max(0, rows.min() - reach), min(h, rows.max() + reach + 1),
                 max(0, cols.min() - reach), min(w, cols.max() + reach + 1))
        outer = (max(0, inner[0] - reach), min(h, inner[1] + reach),
                 max(0, inner[2] - reach), min(w, inner[3] + reach))
        occupied = self.static[outer[0]:outer[1], outer[2]:outer[3]] | \
            sensed[outer[0]:outer[1], outer[2]:outer[3]]
        # Beyond the grid is solid (as for the whole-map clearance): pad where the window
        # reaches the grid's edge.
        pads = ((int(outer[0] == 0), int(outer[1] == h)), (int(outer[2] == 0), int(outer[3] == w)))
        padded = np.pad(occupied, pads, constant_values=True)
        if padded.any():
            local = (ndimage.distance_transform_edt(~padded) - 0.5) * res
        else:
            local = np.full(padded.shape, np.inf)
        local = local[pads[0][0]:padded.shape[0] - pads[0][1],
                      pads[1][0]:padded.shape[1] - pads[1][1]]
        cut = (slice(inner[0] - outer[0], inner[1] - outer[0]),
               slice(inner[2] - outer[2], inner[3] - outer[2]))
        window = (slice(inner[0], inner[1]), slice(inner[2], inner[3]))
        self.distance[window] = local[cut]
        obstacle, impassable = _obstacle(self.distance[window], params)
        flipped = impassable != self.impassable[window]
        self.obstacle[window] = obstacle
        self.impassable[window] = impassable
        if flipped.any():
            full = np.zeros(sensed.shape, bool)
            full[window] = flipped
            self._rewave(full, robot_xy, stop_margin)
        else:
            self.field[window] = np.where(impassable, np.float32(np.inf),
                                          self.target[window] + obstacle)
        return True

    def _rewave(self, flipped: np.ndarray, robot_xy: tuple[float, float],
                stop_margin: float) -> None:
        res = self.resolution
        passable = ~self.impassable
        around = ndimage.binary_dilation(flipped, np.ones((3, 3), bool))
        values = self.target[around]
        values = values[np.isfinite(values)]
        if not len(values):
            self.target[flipped] = np.inf
            self._refield()
            return
        v_min = float(values.min())
        kept = (self.target < v_min) & passable
        frontier = kept & ndimage.binary_dilation(passable & ~kept, np.ones((3, 3), bool))
        seeds = np.argwhere(frontier)
        seed_values = self.target[frontier].astype(np.float64) / res
        goal_rc = world_to_cell(*self.goal, res, self.origin)
        if not len(seeds) or (len(seed_values)
                              and np.ptp(seed_values) >= (N_BUCKETS - 4) * BUCKET):
            # Nothing kept (the goal itself changed) or too wide a frontier: from scratch.
            kept[:] = False
            seeds = np.array([goal_rc]) if inside(passable.shape, *goal_rc) and passable[
                goal_rc] else np.empty((0, 2), np.int64)
            seed_values = np.zeros(len(seeds))
        open_ = passable & ~(kept & ~frontier)
        stop = world_to_cell(*robot_xy, res, self.origin)
        if not (inside(passable.shape, *stop) and open_[stop]) and len(seeds):
            stop = tuple(seeds[0])  # the robot is nearer the goal: only round the change
        elif not inside(passable.shape, *stop):
            stop = None
        marched = march(open_, seeds, seed_values, stop, stop_margin / res) * res
        self.target = np.where(kept, self.target, marched.astype(np.float32))
        self.target[~passable] = np.inf
        self._refield()

    def _refield(self) -> None:
        self.field = np.where(self.impassable, np.float32(np.inf),
                              self.target + self.obstacle).astype(np.float32)

    def route(self, start_xy: tuple[float, float]) -> np.ndarray:
        """(N, 2) world route from ``start_xy`` down the field to the goal; PlanningError
        when the start has no way there."""
        res, origin = self.resolution, self.origin
        rc = world_to_cell(*start_xy, res, origin)
        passable = ~self.impassable
        if not inside(passable.shape, *rc) or not np.isfinite(self.target[rc]):
            raise PlanningError("unreachable", f"({start_xy[0]:.2f}, {start_xy[1]:.2f}) m has "
                                "no way to the goal round the sensed obstacles")
        uv = descend(self.field, self.target / res, passable, _uv(start_xy, res, origin),
                     _uv(self.goal, res, origin), self.params.seed_radius,
                     self.params.route_step)
        if uv is None:
            raise PlanningError("unreachable", "the field has no descent from the robot")
        route = cells_to_world(uv, res, origin)
        route[0], route[-1] = start_xy, self.goal
        return route


def _obstacle(distance: np.ndarray, params: GradientParams) -> tuple[np.ndarray, np.ndarray]:
    free = distance - params.robot_radius
    impassable = free < 0
    ramp = np.clip(1.0 - free / params.obstacle_influence, 0.0, 1.0)
    return (params.obstacle_peak * ramp).astype(np.float32), impassable


def timed_update(state: FieldState, sensed: np.ndarray, robot_xy: tuple[float, float],
                 stop_margin: float) -> tuple[bool, float]:
    """:meth:`FieldState.update` and its wall time (s)."""
    began = time.perf_counter()
    changed = state.update(sensed, robot_xy, stop_margin)
    return changed, time.perf_counter() - began

