"""The distance field as an input of the driver schemas (Follow-Gradient, VFF)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jde_runtime.core.schema import SchemaContext
from schemas.navigation_messages import GRADIENT_STIMULUS, GradientField

QUERY_EVERY_S = 1.0  # s sim time between two queries for a field not heard yet
QUERY_TIMEOUT_S = 1.0  # s wall


@dataclass(frozen=True)
class Field:
    """A decoded ``ok`` GradientField (arrays row 0 at the bottom)."""

    goal_id: int
    field: np.ndarray  # float32 (H, W), m, inf = impassable / unreached
    target: np.ndarray  # float32 (H, W), m to the goal along free space, inf = unreached
    resolution: float  # m per cell
    origin: tuple[float, float]  # m, world position of cell (0, 0)'s lower-left corner
    goal: tuple[float, float]  # m
    route: np.ndarray  # float32 (N, 2), world m
    revision: int = 0  # updates with the obstacles the laser found

    @classmethod
    def from_message(cls, message: GradientField) -> Field:
        return cls(goal_id=message.goal_id, field=message.field_array(),
                   target=message.target_array(), resolution=message.resolution,
                   origin=(message.origin_x, message.origin_y),
                   goal=(message.goal_x, message.goal_y), route=message.route_array(),
                   revision=message.revision)


class FieldInput:
    """Build-Gradient's field for a given goal: the latest one published, or — when it was
    published before this schema subscribed — the one Build-Gradient serves, asked for at
    most every QUERY_EVERY_S. Call from the schema thread only."""

    def __init__(self, ctx: SchemaContext) -> None:
        self._ctx = ctx
        self._key = ctx.keys.stimulus(GRADIENT_STIMULUS)
        self._heard = ctx.subscribe(self._key, GradientField)
        self._field: Field | None = None
        self._asked_at: float | None = None

    def get(self, goal_id: int) -> Field | None:
        """The field of ``goal_id``, its latest revision (None while it is not known or not
        ``ok``)."""
        if goal_id < 1:
            return None
        message = self._heard.value
        if self._field is not None and self._field.goal_id == goal_id:
            if (message is None or message.goal_id != goal_id or message.status != "ok"
                    or message.revision <= self._field.revision):
                return self._field
            self._field = Field.from_message(message)
            return self._field
        if message is None or message.goal_id != goal_id:
            now = self._ctx.now()
            if self._asked_at is not None and 0.0 <= now - self._asked_at < QUERY_EVERY_S:
                return None
            self._asked_at = now
            message = self._ctx.query(self._key, GradientField, timeout=QUERY_TIMEOUT_S)
        if message is None or message.goal_id != goal_id or message.status != "ok":
            return None
        self._field = Field.from_message(message)
        return self._field
