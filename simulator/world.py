"""The physical world: pymunk space with static walls, robot, intruder and movers.

Bodies are driven by :mod:`simulator.drive` (the command sets the velocity the tyres can
reach; pymunk resolves contacts). Collisions of the robot are detected with pymunk collision
handlers and reported once per new contact with a wall, a mover or the intruder.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pymunk

from maps import OccupancyMap
from simulator.drive import DriveParams, drive_step
from simulator.movers import MoverPath, check_mover
from simulator.sim_messages import MoverSpec
from simulator.walls import merge_rectangles

ROBOT, INTRUDER, MOVER, WALL = 1, 2, 3, 4
WALL_LABEL, INTRUDER_LABEL = "wall", "intruder"
BORDER = 1.0  # m, thickness of the solid frame around the map


@dataclass(frozen=True)
class CollisionEvent:
    stamp: float  # s, sim time
    count: int  # robot collisions since the reset
    x: float  # m, contact point
    y: float
    other: str  # "wall", "mover:<name>" or "intruder"


class Base:
    """A differential-drive body: the latest (V, W) command and its watchdog."""

    def __init__(self, space: pymunk.Space, params: DriveParams, pose: tuple[float, float, float],
                 collision_type: int, watchdog_s: float) -> None:
        self.params = params
        self.watchdog_s = watchdog_s
        if params.footprint:  # a uniform plate of that polygon
            corners = list(params.footprint)
            self.body = pymunk.Body(params.mass, pymunk.moment_for_poly(params.mass, corners))
            self.shape: pymunk.Shape = pymunk.Poly(self.body, corners)
        else:  # a uniform disc
            self.body = pymunk.Body(params.mass, pymunk.moment_for_circle(params.mass, 0.0,
                                                                          params.radius))
            self.shape = pymunk.Circle(self.body, params.radius)
        self.body.position = (pose[0], pose[1])
        self.body.angle = pose[2]
        self.shape.collision_type = collision_type
        self.shape.friction = 0.2
        self.shape.elasticity = 0.0
        space.add(self.body, self.shape)
        self.cmd_v = 0.0  # m/s
        self.cmd_w = 0.0  # rad/s
        self.source = ""
        self.last_command = -math.inf  # s, sim time of the last valid command
        self.v = self.u = self.w = 0.0  # robot frame, after the last step
        self.stopped = True  # the watchdog holds the base (no fresh command)
        self.sense()

    def command(self, v: float, w: float, source: str, now: float) -> None:
        self.cmd_v, self.cmd_w, self.source, self.last_command = v, w, source, now

    def drive(self, dt: float, now: float) -> None:
        """Set the body velocity for the coming step from the command (or the watchdog)."""
        self.stopped = now - self.last_command > self.watchdog_s
        if self.stopped:
            v, u, w = drive_step(self.v, self.u, self.w, 0.0, 0.0, dt, self.params)
        else:
            v, u, w = drive_step(self.v, self.u, self.w, self.cmd_v, self.cmd_w, dt,
                                 self.params)
        c, s = self._cos, self._sin
        self.body.velocity = (v * c - u * s, v * s + u * c)
        self.body.angular_velocity = w

    def sense(self) -> None:
        """Read back the robot-frame velocity after a step (contacts may have changed it);
        :meth:`drive` starts from it."""
        body = self.body
        angle = body.angle
        self._cos = c = math.cos(angle)
        self._sin = s = math.sin(angle)
        vx, vy = body.velocity
        self.v = vx * c + vy * s
        self.u = -vx * s + vy * c
        self.w = body.angular_velocity

    @property
    def pose(self) -> tuple[float, float, float]:
        x, y = self.body.position
        return x, y, self.body.angle


class Mover:
    """A kinematic obstacle following a :class:`MoverPath`."""

    def __init__(self, space: pymunk.Space, spec: MoverSpec, index: int) -> None:
        check_mover(spec)
        self.spec = spec
        self.label = f"mover:{spec.name or index}"
        self.path = MoverPath(spec.path, spec.speed, spec.loop)
        self.body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        x, y, heading = self.path.at(0.0)
        self.body.position = (x, y)
        self.body.angle = heading
        if spec.shape == "circle":
            self.shape = pymunk.Circle(self.body, spec.size[0])
        else:
            self.shape = pymunk.Poly.create_box(self.body, (spec.size[0], spec.size[1]))
        self.shape.collision_type = MOVER
        space.add(self.body, self.shape)

    def drive(self, t: float, dt: float) -> None:
        """Place the body at its path position at ``t`` moving toward the one at ``t + dt``."""
        x, y, heading = self.path.at(t)
        nx, ny, _ = self.path.at(t + dt)
        self.body.position = (x, y)
        self.body.angle = heading
        self.body.velocity = ((nx - x) / dt, (ny - y) / dt)


@dataclass
class _Contacts:
    touching: dict[str, set[int]] = field(default_factory=dict)
    events: list[CollisionEvent] = field(default_factory=list)
    count: int = 0


class World:
    """One configured world: a map, the robot, optional intruder and movers. ``step(dt)``."""

    def __init__(self, occupancy: OccupancyMap, robot: DriveParams,
                 pose: tuple[float, float, float], *, movers: list[MoverSpec] = (),
                 intruder: tuple[float, float, float] | None = None,
                 intruder_params: DriveParams | None = None, watchdog_s: float = 0.3,
                 wall_rects: list[tuple[int, int, int, int]] | None = None) -> None:
        self.map = occupancy
        self.time = 0.0  # s, sim time since the reset
        self.space = pymunk.Space()
        self.space.iterations = 10
        self._add_walls(wall_rects if wall_rects is not None else merge_rectangles(occupancy.solid))
        self.robot = Base(self.space, robot, pose, ROBOT, watchdog_s)
        self.intruder = (Base(self.space, intruder_params or robot, intruder, INTRUDER, watchdog_s)
                         if intruder is not None else None)
        self.movers = [Mover(self.space, spec, i) for i, spec in enumerate(movers)]
        self._labels: dict[int, str] = {id(m.shape): m.label for m in self.movers}
        self._contacts = _Contacts()
        for other in (WALL, MOVER, INTRUDER):
            self.space.on_collision(ROBOT, other, begin=self._begin, separate=self._separate)
        for mover in self.movers:
            mover.drive(0.0, 1e-3)
        self._circles = np.zeros((0, 3))
        self._boxes = np.zeros((0, 5))

    def _add_walls(self, rects: list[tuple[int, int, int, int]]) -> None:
        m = self.map
        ox, oy = m.origin[0], m.origin[1]
        res = m.resolution
        static = self.space.static_body
        boxes = [(ox + c0 * res, oy + r0 * res, ox + c1 * res, oy + r1 * res)
                 for r0, c0, r1, c1 in rects]
        # Outside the map is solid, as it is for the laser.
        x1, y1 = ox + m.width_m, oy + m.height_m
        boxes += [(ox - BORDER, oy - BORDER, x1 + BORDER, oy), (ox - BORDER, y1, x1 + BORDER,
                  y1 + BORDER), (ox - BORDER, oy, ox, y1), (x1, oy, x1 + BORDER, y1)]
        shapes = []
        for left, bottom, right, top in boxes:
            shape = pymunk.Poly.create_box_bb(static, pymunk.BB(left, bottom, right, top))
            shape.collision_type = WALL
            shape.friction = 0.2
            shapes.append(shape)
        self.space.add(*shapes)
        self.wall_count = len(shapes)

    def _label(self, shape: pymunk.Shape) -> str:
        if shape.collision_type == WALL:
            return WALL_LABEL
        if shape.collision_type == INTRUDER:
            return INTRUDER_LABEL
        return self._labels.get(id(shape), "mover:?")

    def _begin(self, arbiter: pymunk.Arbiter, _space: pymunk.Space, _data: object) -> None:
        other = arbiter.shapes[1]
        label = self._label(other)
        touching = self._contacts.touching.setdefault(label, set())
        if not touching:
            points = arbiter.contact_point_set.points
            x, y = points[0].point_a if points else self.robot.body.position
            self._contacts.count += 1
            self._contacts.events.append(CollisionEvent(self.time, self._contacts.count,
                                                        float(x), float(y), label))
        touching.add(id(other))

    def _separate(self, arbiter: pymunk.Arbiter, _space: pymunk.Space, _data: object) -> None:
        other = arbiter.shapes[1]
        self._contacts.touching.get(self._label(other), set()).discard(id(other))

    @property
    def collisions(self) -> int:
        """Robot collisions (new contacts) since the reset."""
        return self._contacts.count

    def take_collisions(self) -> list[CollisionEvent]:
        """The collision events since the last call."""
        events = self._contacts.events
        if not events:
            return events
        self._contacts.events = []
        return events

    def step(self, dt: float) -> None:
        """Advance the world by ``dt`` s of sim time."""
        now = self.time
        self.robot.drive(dt, now)
        if self.intruder is not None:
            self.intruder.drive(dt, now)
        for mover in self.movers:
            mover.drive(now, dt)
        self.space.step(dt)
        self.time = now + dt
        self.robot.sense()
        if self.intruder is not None:
            self.intruder.sense()

    def obstacles(self) -> tuple[np.ndarray, np.ndarray]:
        """Laser shapes of the moving things (circles (N, 3), boxes (M, 5)), excluding the
        robot itself."""
        circles = []
        boxes = []
        for mover in self.movers:
            x, y = mover.body.position
            if mover.spec.shape == "circle":
                circles.append((x, y, mover.spec.size[0]))
            else:
                boxes.append((x, y, mover.spec.size[0] / 2, mover.spec.size[1] / 2,
                              mover.body.angle))
        if self.intruder is not None:
            x, y = self.intruder.body.position
            circles.append((x, y, self.intruder.params.radius))
        if not circles and not boxes:
            return self._circles, self._boxes
        return (np.array(circles, dtype=np.float64).reshape(-1, 3),
                np.array(boxes, dtype=np.float64).reshape(-1, 5))
