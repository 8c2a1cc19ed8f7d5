"""Build-Gradient (paper, section 3.1): a perceptive schema that builds the distance field
of the destination from the map and the robot position, with the reference route, and
publishes it as the ``gradient`` stimulus. The GradientField itself is the done flag that
Navigation waits for (its goal_id and status); afterwards the schema does nothing until a
new goal is modulated in."""

from __future__ import annotations

from typing import Any

from jde_runtime.protocol import OccupancyGrid, Pose, pack_array
from jde_runtime.schema import Schema
from jde_runtime.states import SchemaKind
from maps import OccupancyMap
from navigation.gradient import GradientParams, PlanningError, plan_gradient, warm_up
from schemas.messages import GRADIENT_STIMULUS, GradientField

GOAL_PARAMS = ("goal_x", "goal_y", "goal_id")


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

    def setup(self) -> None:
        GradientParams.from_params(self.params)  # a bad parameter shows at start, not later
        self.ctx.log.info("planner kernels ready in %.2f s", warm_up())
        self._pose = self.ctx.subscribe(self.ctx.keys.pose, Pose)
        self._key = self.ctx.keys.stimulus(GRADIENT_STIMULUS)
        self._latest: GradientField | None = None
        self._built_for = 0  # goal_id of the published field
        self.ctx.serve(self._key, lambda: self._latest)

    def on_wake(self) -> None:
        self._built_for = 0

    def on_modulate(self, changed: dict[str, Any]) -> None:
        if any(name in changed for name in GOAL_PARAMS):
            self._built_for = 0

    def iterate(self) -> None:
        goal_id = int(self.params["goal_id"])
        if goal_id < 1 or self._built_for == goal_id:
            return
        pose = self._pose.value
        if pose is None:
            return  # no robot position yet: try again next period
        goal = (float(self.params["goal_x"]), float(self.params["goal_y"]))
        grid = self.ctx.query(self.ctx.keys.map, OccupancyGrid,
                              timeout=float(self.params["map_timeout_s"]))
        if grid is None:
            field = GradientField(goal_id=goal_id, status="no_map", goal_x=goal[0],
                                  goal_y=goal[1], message="the map query got no reply")
        else:
            field = build_field(grid, (pose.x, pose.y), goal, goal_id,
                                GradientParams.from_params(self.params))
        self._latest = field
        self._built_for = goal_id
        self.ctx.publish(self._key, field)
        self.ctx.log.info("field for goal %d (%.2f, %.2f): %s %s (%.3f s)", goal_id, *goal,
                          field.status, field.message, field.build_time_s)
