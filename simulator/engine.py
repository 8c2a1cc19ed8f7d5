"""The simulation proper, without transport: configure, step, and emit stamped messages.

:class:`Simulation` owns a :class:`~simulator.world.World` and a laser, advances sim time by
a fixed ``dt`` per :meth:`Simulation.step`, and hands every message that falls due to
``emit(key, message)``: Clock, Pose, LaserScan, intruder Pose and Collision, at rates counted
in physics steps so they stay exact in sim time at any real-time factor. Sim time restarts at
0 and ``run`` increments at every :meth:`Simulation.configure`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgpack
import numpy as np
from scipy import ndimage

from jde_runtime.config.robot_body import RobotSpec
from jde_runtime.wire.codec import MAX_COORD, Message
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import Clock, MotorCommand
from maps import MapError, OccupancyMap, load_map
from robot_interface.messages import Collision, LaserScan, OccupancyGrid, Pose
from simulator.drive import DriveParams
from simulator.laser import Laser, LaserParams
from simulator.movers import check_mover
from simulator.sim_messages import MoverSpec, MoverStates, SimReply, SimReset
from simulator.walls import merge_rectangles
from simulator.world import Base, World

log = logging.getLogger("jde.sim")
Emit = Callable[[str, Message], None]
START_CLEARANCE = 0.1  # m beyond the robot radius, for the default start pose


@dataclass(frozen=True)
class SimConfig:
    """Everything fixed for the simulator's life (the ``simulator:`` parameters)."""

    dt: float = 0.01  # s, physics step
    clock_hz: float = 50.0  # Hz sim
    pose_hz: float = 20.0  # Hz sim
    laser_hz: float = 10.0  # Hz sim
    watchdog_s: float = 0.3  # s sim
    robot: DriveParams = field(default_factory=DriveParams)
    intruder: DriveParams = field(default_factory=DriveParams)
    laser: LaserParams = field(default_factory=LaserParams)
    seed: int | None = None

    def __post_init__(self) -> None:
        if not 0.0 < self.dt <= 0.05:
            raise ValueError(f"dt must be in (0, 0.05] s, got {self.dt}")
        if not self.watchdog_s > 0.0:
            raise ValueError(f"watchdog_s must be > 0 s, got {self.watchdog_s}")
        for name in ("clock_hz", "pose_hz", "laser_hz"):
            self.every(name)

    def every(self, name: str) -> int:
        """Physics steps between two publications of a ``*_hz`` rate."""
        hz = getattr(self, name)
        if not hz > 0.0:
            raise ValueError(f"{name} must be > 0 Hz, got {hz}")
        steps = 1.0 / (hz * self.dt)
        if steps < 1.0 - 1e-9 or abs(steps - round(steps)) > 1e-6 * steps:
            raise ValueError(f"{name} = {hz} Hz is not a whole number of dt = {self.dt} s steps")
        return round(steps)

    @classmethod
    def from_params(cls, params: dict[str, Any], **overrides: Any) -> SimConfig:
        """Build from the ``simulator:`` section of params.yaml (see its comments)."""
        p = {**params, **{k: v for k, v in overrides.items() if v is not None}}
        body = RobotSpec.from_params(p)  # the robot: section (jde_runtime.config.robot_body)
        drive = {k: getattr(body, k) for k in ("max_speed", "max_rotation", "accel", "brake",
                                                "angular_accel")}
        drive.update(mass=p["mass"], friction=p["friction"])
        robot = DriveParams(radius=body.radius, footprint=body.footprint, **drive)
        intruder = DriveParams(radius=p["intruder_radius"], **drive)
        laser = LaserParams(beams=int(p["laser_beams"]), fov_deg=float(p["laser_fov_deg"]),
                            range_max=float(p["laser_range"]), noise=float(p["laser_noise"]))
        return cls(dt=p["dt"], clock_hz=p["clock_hz"], pose_hz=p["pose_hz"],
                   laser_hz=p["laser_hz"], watchdog_s=p["watchdog_s"], robot=robot,
                   intruder=intruder, laser=laser, seed=p.get("seed"))


def default_pose(occupancy: OccupancyMap, radius: float) -> tuple[float, float, float]:
    """The free spot nearest the map centre with ``radius`` + clearance around it, heading 0."""
    free = ~occupancy.solid
    free[[0, -1], :] = False
    free[:, [0, -1]] = False
    clearance = ndimage.distance_transform_edt(free) * occupancy.resolution
    candidates = np.argwhere(clearance > radius + START_CLEARANCE + occupancy.resolution)
    if len(candidates) == 0:
        raise MapError(f"{occupancy.source}: no free spot wide enough for the robot")
    centre = np.array([occupancy.height / 2, occupancy.width / 2])
    row, col = candidates[np.argmin(((candidates - centre) ** 2).sum(axis=1))]
    x, y = occupancy.cell_to_world(int(row), int(col))
    return x, y, 0.0


def encode(message: Message) -> bytes:
    """``message.encode()`` for the flat messages the simulator emits (scalars and bytes),
    without the generic field walk: the simulator sends thousands per wall second."""
    return msgpack.packb(vars(message), use_bin_type=True)


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


class Simulation:
    """One simulated robot world, reconfigurable at run time. Single-threaded: call every
    method from the simulation thread."""

    def __init__(self, config: SimConfig, keys: Keys, emit: Emit,
                 map_dirs: Sequence[Path] = ()) -> None:
        self.config = config
        # The directories a reset may name maps from (simulator/map_dirs.py); () = any path,
        # for in-process worlds whose requests come from the caller's own code.
        self.map_dirs = tuple(map_dirs)
        self.keys = keys
        self._emit = emit
        self._rng = np.random.default_rng(config.seed)
        self._clock_every = config.every("clock_hz")
        self._pose_every = config.every("pose_hz")
        self._laser_every = config.every("laser_hz")
        self.map: OccupancyMap | None = None  # the world's
        self.known_map: OccupancyMap | None = None  # the one served to map queries
        self.map_version = 0
        self.run = -1
        self.steps = 0  # physics steps since start (all runs)
        self.scan_seq = 0
        self.measured_rate = 0.0  # sim s per wall s, set by the driving loop
        # Off while lockstep holds the world at every scheduled instant: each hold publishes
        # its own clock (SimService), and one at every clock_hz period besides would only make
        # every process of the stack wake up for nothing between the instants.
        self.periodic_clock = True
        self.world: World | None = None
        self._walls: dict[str, list[tuple[int, int, int, int]]] = {}
        self._grid_message: OccupancyGrid | None = None
        self._laser: Laser | None = None
        self._run_steps = 0

    # --- configuration ------------------------------------------------------------------
    def configure(self, request: SimReset) -> SimReply:
        """Apply a reset (map, pose, movers, intruder) or refuse it with a clear error; a
        refused request changes nothing."""
        try:
            occupancy = self._resolve_map(request.map)
            known = self._resolve_known(request.known_map, occupancy)
            pose = self._check_pose(occupancy, request.pose, self.config.robot.outer_radius,
                                    "pose")
            intruder = (self._check_pose(occupancy, request.intruder,
                                         self.config.intruder.radius, "intruder")
                        if request.intruder else None)
            for spec in request.movers:
                check_mover(spec)
        except (MapError, ValueError) as error:
            return SimReply(ok=False, error=str(error), run=max(self.run, 0),
                            map_version=self.map_version)
        if known is not self.known_map:
            self.known_map = known
            self.map_version += 1
            self._grid_message = None
        if occupancy is not self.map:
            self.map = occupancy
            self._laser = Laser(self.config.laser, occupancy.solid, occupancy.resolution,
                                occupancy.origin[:2], self._rng)
        walls = self._walls.setdefault(occupancy.source, merge_rectangles(occupancy.solid))
        self.world = World(occupancy, self.config.robot, pose, movers=list(request.movers),
                           intruder=intruder, intruder_params=self.config.intruder,
                           watchdog_s=self.config.watchdog_s, wall_rects=walls)
        self.run += 1
        self._run_steps = 0
        log.info("run %d: map %s (%d×%d cells, %.2f m, %d wall shapes), robot at "
                 "(%.2f, %.2f, %.2f), %d mover(s)%s", self.run, occupancy.name, occupancy.width,
                 occupancy.height, occupancy.resolution, self.world.wall_count, *pose,
                 len(request.movers), ", intruder" if intruder else "")
        self.publish_clock()
        self._publish_poses(movers_changed=True)
        return SimReply(ok=True, run=self.run, map_version=self.map_version)

    def _resolve_map(self, name: str) -> OccupancyMap:
        if not name:
            if self.map is None:
                raise MapError("no map loaded yet: the request must name one")
            return self.map
        occupancy = load_map(name, self.map_dirs)
        if self.map is not None and occupancy.source == self.map.source:
            return self.map
        return occupancy

    def _resolve_known(self, name: str, world: OccupancyMap) -> OccupancyMap:
        if not name or name == world.source:
            return world
        occupancy = load_map(name, self.map_dirs)  # the same allow-list as the world's map
        if self.known_map is not None and occupancy.source == self.known_map.source:
            return self.known_map
        return occupancy

    @staticmethod
    def _check_pose(occupancy: OccupancyMap, pose: list[float], radius: float,
                    what: str) -> tuple[float, float, float]:
        if not pose:
            return default_pose(occupancy, radius)
        if len(pose) != 3:
            raise ValueError(f"{what} must be [x, y, theta], got {pose}")
        x, y, theta = (float(v) for v in pose)
        # Checked here too (the wire does it for Zenoh requests): in-process callers reach this
        # directly, and an infinite cell index would overflow.
        if not all(math.isfinite(v) and abs(v) <= MAX_COORD for v in (x, y, theta)):
            raise ValueError(f"{what} must be finite numbers within ±{MAX_COORD:g}, got {pose}")
        if not occupancy.contains(x, y):
            raise ValueError(f"{what} ({x:.2f}, {y:.2f}) is outside map {occupancy.name}")
        if not occupancy.disc_free(x, y, radius):
            raise ValueError(f"{what} ({x:.2f}, {y:.2f}) is inside a wall of map "
                             f"{occupancy.name} (radius {radius} m)")
        return x, y, theta

    def grid_message(self) -> OccupancyGrid:
        """The map the planner is given (the world's unless the reset named a known map) as a
        message (its version changes with every change of it)."""
        if self._grid_message is None:
            assert self.known_map is not None, "configure() first"
            self._grid_message = self.known_map.to_message(self.map_version)
        return self._grid_message

    # --- running --------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """s, sim time since the last reset."""
        return self.world.time if self.world is not None else 0.0

    def command(self, command: MotorCommand, *, intruder: bool = False) -> None:
        """Apply a validated motor command now (it feeds the watchdog)."""
        world = self.world
        base = world.intruder if intruder else world.robot
        if base is not None:
            base.command(command.v, command.w, command.source, world.time)

    def step(self) -> None:
        """Advance one physics step and emit whatever falls due."""
        world = self.world
        world.step(self.config.dt)
        self.steps += 1
        self._run_steps += 1
        n = self._run_steps
        for event in world.take_collisions():
            self._emit(self.keys.collision, Collision(stamp=event.stamp, count=event.count,
                                                      x=event.x, y=event.y, other=event.other))
        # The scan last before the clock: what waits for it (VFF's iteration) starts soonest.
        if n % self._pose_every == 0:
            self._publish_poses()
        if n % self._laser_every == 0:
            self._publish_scan()
        if self.periodic_clock and n % self._clock_every == 0:
            self.publish_clock()

    def scan(self) -> np.ndarray:
        """Ranges (m) seen by the robot now."""
        circles, boxes = self.world.obstacles()
        x, y, theta = self.world.robot.pose
        return self._laser.scan(x, y, theta, circles, boxes)

    def _publish_scan(self) -> None:
        x, y, theta = self.world.robot.pose
        ranges = self.scan()
        self.scan_seq += 1
        laser = self.config.laser
        self._emit(self.keys.laser, LaserScan(
            stamp=self.world.time, seq=self.scan_seq, angle_min=laser.angle_min,
            angle_increment=laser.angle_increment, range_max=laser.range_max,
            count=laser.beams, ranges=ranges.tobytes(), x=x, y=y, theta=_wrap(theta)))

    def _publish_poses(self, movers_changed: bool = False) -> None:
        world = self.world
        self._emit(self.keys.pose, self._pose(world.robot, world.collisions))
        if world.intruder is not None:
            self._emit(self.keys.intruder_pose, self._pose(world.intruder, 0))
        if world.movers or movers_changed:  # an empty list once tells viewers they are gone
            self._emit(self.keys.movers, self._movers(world))

    def _movers(self, world: World) -> MoverStates:
        rows = [(*mover.body.position, mover.body.angle, mover.spec.size[0],
                 mover.spec.size[1] if len(mover.spec.size) > 1 else 0.0)
                for mover in world.movers]
        return MoverStates(stamp=world.time, names=[m.label for m in world.movers],
                           shapes=[m.spec.shape for m in world.movers],
                           poses=np.array(rows, "<f4").reshape(-1, 5).tobytes())

    def _pose(self, base: Base, collisions: int) -> Pose:
        x, y, theta = base.pose
        return Pose(stamp=self.world.time, x=x, y=y, theta=_wrap(theta), v=base.v, w=base.w,
                    lateral=base.u, controller=base.source, collisions=collisions)

    def publish_clock(self) -> None:
        self._emit(self.keys.clock, Clock(stamp=self.world.time, rate=self.measured_rate,
                                          run=self.run))


def reset_request(map_name: str = "", pose: tuple[float, float, float] | None = None,
                  movers: list[MoverSpec] | None = None,
                  intruder: tuple[float, float, float] | None = None,
                  known_map: str = "") -> SimReset:
    """A :class:`SimReset` from plain values (None = default)."""
    return SimReset(map=map_name, pose=list(pose) if pose else [], movers=list(movers or []),
                    intruder=list(intruder) if intruder else [], known_map=known_map)
