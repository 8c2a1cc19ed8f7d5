"""Build-Gradient (paper, section 3.1): a perceptive schema that builds the distance field
of the destination from the map and the robot position, with the reference route, and
publishes it as the ``gradient`` stimulus. The GradientField itself is the done flag that
Navigation waits for (its goal_id and status), and Navigation sleeps it then.

When Navigation wakes it again for the same goal (the way is blocked by something the map
does not hold), it keeps the field up to date with the obstacles the laser found (the
``sensed`` stimulus of the Obstacles schema): each change is put into the field
incrementally (:mod:`navigation.replan`), the route redrawn from the robot, and the field
published again with the next ``revision``. Sensed cells that clear leave the field again.
When the sensed obstacles close every way (at the clutter's floor too: a gap narrower than
the inflation, or cells sensed wider than the thing), the map's own field is published
again, and the drivers find the way through the clutter as they did before tracking (VFF
with its guard); the next change of the sensed cells that leaves a way is followed again."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from jde_runtime.config.settings import SettingsOf
from jde_runtime.core.schema import Schema
from jde_runtime.core.states import SchemaKind
from jde_runtime.wire.codec import pack_array
from maps import OccupancyMap
from navigation.gradient import GradientParams, PlanningError, plan_gradient, warm_up
from navigation.grid import path_length
from navigation.replan import FieldState, timed_update
from robot_interface.messages import OccupancyGrid, Pose
from schemas.body import planner_choices, planner_params
from schemas.navigation_messages import (
    GRADIENT_STIMULUS,
    SENSED_STIMULUS,
    GradientField,
    SensedObstacles,
)
from schemas.navigation_parameters import BuildGradientSettings

GOAL_PARAMS = ("goal_x", "goal_y", "goal_id")


TIGHTER_HELPS = ("unreachable", "start_in_obstacle", "goal_in_obstacle")
"""Planner failures a smaller inflation may cure."""


def build_field(grid: OccupancyGrid, start: tuple[float, float], goal: tuple[float, float],
                goal_id: int, params: GradientParams) -> GradientField:
    """The stimulus for one goal: status ``ok`` with the field, the target field and the
    route (start → goal, world m), or the planner's failure reason. Unknown map cells count
    as occupied."""
    base: dict[str, Any] = dict(goal_id=goal_id, goal_x=float(goal[0]), goal_y=float(goal[1]),
                                start_x=float(start[0]), start_y=float(start[1]),
                                map_version=grid.version, resolution=grid.resolution,
                                origin_x=grid.origin_x, origin_y=grid.origin_y)
    occupancy = OccupancyMap.from_message(grid)
    try:
        plan = plan_gradient(occupancy.solid, grid.resolution, (grid.origin_x, grid.origin_y),
                             start, goal, params)
    except PlanningError as error:
        return GradientField(status=error.reason, message=str(error)[:1000], **base)
    return GradientField(
        status="ok", message=f"route {plan.route_length_m:.2f} m",
        width=grid.width, height=grid.height, field=pack_array(plan.field),
        target=pack_array(plan.target), route=pack_array(plan.route),
        build_time_s=plan.elapsed_s, **base)


class BuildGradient(Schema):
    kind = SchemaKind.PERCEPTIVE
    node = "build-gradient"

    settings = SettingsOf(BuildGradientSettings)

    def setup(self) -> None:
        planner_params(self.params)  # a bad parameter shows at start, not later
        self.ctx.log.info("planner kernels ready in %.2f s", warm_up())
        self._pose = self.ctx.subscribe(self.ctx.keys.pose, Pose)
        self._key = self.ctx.keys.stimulus(GRADIENT_STIMULUS)
        self._sensed = self.ctx.subscribe(self.ctx.keys.stimulus(SENSED_STIMULUS),
                                          SensedObstacles)
        self._latest: GradientField | None = None
        self._mapped: GradientField | None = None  # the field of the map alone, as built
        self._built_for = 0  # goal_id of the published field
        self._grid: OccupancyGrid | None = None  # the map the field was built on
        self._state: FieldState | None = None  # for the updates with sensed obstacles
        self._planner = planner_params(self.params)  # the inflation the field was built with
        self._sensed_stamp = -1.0
        self._built_at = 0.0  # s sim time of the latest build
        self._say_again = False  # publish the kept field once more (see on_wake)
        self.ctx.serve(self._key, lambda: self._latest)

    def on_wake(self) -> None:
        if self._latest is None or self._latest.status != "ok":
            self._built_for = 0  # a failed build is tried again; a good one is kept
        else:
            # ... and said again: whoever woke it may be a restarted Navigation that never
            # heard it (a Navigation that did ignores a revision it already has).
            self._say_again = True

    def on_clock_reset(self) -> None:
        # A new simulation: the robot is elsewhere, perhaps in another world.
        self._latest, self._built_for, self._grid, self._state = None, 0, None, None
        self._mapped = None

    def on_modulate(self, changed: dict[str, Any]) -> None:
        if any(name in changed for name in GOAL_PARAMS):
            self._built_for = 0

    def iterate(self) -> None:
        goal_id = self.settings.goal_id
        if goal_id < 1:
            return
        if self._built_for == goal_id:
            if self._say_again and self._latest is not None:
                self.ctx.publish(self._key, self._latest)
            self._say_again = False
            self._track_sensed()
            return
        pose = self._pose.value
        if pose is None:
            return  # no robot position yet: try again next period
        goal = (self.settings.goal_x, self.settings.goal_y)
        grid = self.ctx.query(self.ctx.keys.map, OccupancyGrid,
                              timeout=self.settings.map_timeout_s)
        if grid is None:
            field = GradientField(goal_id=goal_id, status="no_map", goal_x=goal[0],
                                  goal_y=goal[1], message="the map query got no reply")
        else:
            for params in planner_choices(self.params):  # room to spare, else the floor
                field = build_field(grid, (pose.x, pose.y), goal, goal_id, params)
                self._planner = params
                if field.status not in TIGHTER_HELPS:
                    break
        self._latest, self._mapped, self._say_again = field, field, False
        self._built_for = goal_id
        self._grid, self._state, self._sensed_stamp = grid, None, -1.0
        self._built_at = self.ctx.now()
        self.ctx.publish(self._key, field)
        self.ctx.log.info("field for goal %d (%.2f, %.2f): %s %s (%.3f s)", goal_id, *goal,
                          field.status, field.message, field.build_time_s)

    def _track_sensed(self) -> None:
        """Put the latest sensed obstacles into the field of the current goal."""
        latest, sensed, pose = self._latest, self._sensed.value, self._pose.value
        if (latest is None or latest.status != "ok" or sensed is None or pose is None
                or self._grid is None or sensed.stamp == self._sensed_stamp):
            return
        if not self._built_at <= sensed.stamp <= self.ctx.now():
            return  # sensed before this field (another run, another goal): not this world
        if (sensed.width, sensed.height) != (latest.width, latest.height) or abs(
                sensed.resolution - latest.resolution) > 1e-9:
            return  # sensed on another grid (another map, or another goal's field)
        self._sensed_stamp = sensed.stamp
        params = self._planner
        if self._state is None:
            occupancy = OccupancyMap.from_message(self._grid)
            self._state = FieldState.build(occupancy.solid, latest.target_array(),
                                           latest.resolution,
                                           (latest.origin_x, latest.origin_y),
                                           (latest.goal_x, latest.goal_y), params)
        state = self._state
        changed, elapsed = timed_update(state, sensed.mask(), (pose.x, pose.y),
                                        self.settings.replan_margin)
        if not changed:
            return
        cells = int(state.sensed.sum())
        try:
            route = state.route((pose.x, pose.y))
        except PlanningError as error:
            self.ctx.log.warning("goal %d: %s: the map's field until a way opens", latest.goal_id,
                                 error)
            tight = planner_choices(self.params)[-1]
            if params != tight:  # the sensed obstacles closed the roomy ways: next period
                self._planner, self._state, self._sensed_stamp = tight, None, -1.0  # the floor
            mapped = self._mapped if self._mapped is not None else latest
            self._latest = dataclasses.replace(
                mapped, revision=latest.revision + 1, sensed_cells=cells,
                start_x=float(pose.x), start_y=float(pose.y), build_time_s=elapsed,
                message=f"no way round {cells} sensed cells: the map's field")
            self.ctx.publish(self._key, self._latest)
            return
        self._latest = dataclasses.replace(
            latest, field=pack_array(state.field), target=pack_array(state.target),
            route=pack_array(route.astype(np.float32)), revision=latest.revision + 1,
            sensed_cells=cells, start_x=float(pose.x), start_y=float(pose.y),
            build_time_s=elapsed,
            message=f"route {path_length(route):.2f} m round {cells} sensed cells")
        self.ctx.publish(self._key, self._latest)
        self.ctx.log.info("goal %d: field revision %d with %d sensed cells (%.3f s)",
                          latest.goal_id, self._latest.revision, cells, elapsed)
