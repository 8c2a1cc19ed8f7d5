"""What a viewer knows about one robot, fed sample by sample from Zenoh callbacks.

Callbacks must never block, and at 20× sim rate thousands of samples arrive per wall second,
so :meth:`LiveState.feed` only stores the latest raw payload of most keys; they are decoded
when a frame is drawn (:meth:`LiveState.snapshot`, a few times per second). Only what must
not be missed is decoded on arrival: poses (the trail), navigation statuses (a new goal
clears the trail), state changes, and the rare gradient field.
"""

from __future__ import annotations

import argparse
import functools
import math
import sys
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

from jde_runtime.config import params as parameters
from jde_runtime.config.robot_body import RobotSpec
from jde_runtime.plumbing.process import setup_logging, stop_on_signals
from jde_runtime.transport.zenoh_session import ZenohSettings, check_endpoint, settings_from_args
from jde_runtime.wire.codec import MalformedMessage, Message
from jde_runtime.wire.keys import Keys, check_name
from jde_runtime.wire.runtime_messages import Clock, IterationReport, StateChange, TreeReply
from robot_interface.messages import LaserScan, OccupancyGrid, Pose
from schemas.navigation_messages import GradientField, NavigationStatus
from schemas.rectangle import described_robot, security_sizes
from simulator.sim_messages import MoverStates, SimStats

TRAIL_STEP = 0.03  # m: a pose further than this from the last trail point extends the trail
TRAIL_MAX = 20_000  # points kept (a long run is thinned to every other point beyond this)
STALE_PERIODS = 5.0  # an awake schema whose last iteration is older than this many periods
STALE_MIN_S = 0.5  # (and than this, in sim seconds) is STALE
T = TypeVar("T")


def radii(params_file: str | None) -> tuple[float, float]:
    """Robot and intruder radius (m): the robot description's and the simulator's."""
    sim = parameters.node_params("simulator", params_file)
    return RobotSpec.from_params(sim).radius, float(sim["intruder_radius"])


def security_rectangle(params: Mapping[str, Any], vff_state: str) -> dict[str, Any] | None:
    """VFF's security rectangle to draw (front, back, half_width: m from the robot centre;
    invaded while VFF is READY or ACTIVE), derived from VFF's parameters as its describe
    reply gives them (the body's ``robot.*`` and the reaches: schemas.body); None without
    them (no VFF yet, or another kind of VFF)."""
    try:
        sizes = security_sizes(params)
    except (KeyError, TypeError, ValueError):
        return None
    return {"front": sizes["security_front"], "back": sizes["security_back"],
            "half_width": sizes["security_half_width"],
            "invaded": vff_state in ("READY", "ACTIVE")}


def described_body(params: Mapping[str, Any]) -> tuple[float, list[list[float]]] | None:
    """(radius m, corners [[x, y], ...] m in the robot frame, [] for the disc) of the robot
    VFF's parameters describe (its describe reply: the body the stack drives, a scenario's
    included); None without them."""
    if not params:
        return None
    try:
        robot = described_robot(params)
    except (KeyError, TypeError, ValueError):
        return None
    return robot.radius, [list(corner) for corner in robot.footprint]


def checked_live_arguments(args: argparse.Namespace) -> tuple[float, float]:
    """What jde view and jde record take alike, checked (router endpoint, robot name): the
    robot's and the intruder's radius (m) of :func:`radii`; ValueError or ParameterError for
    bad input."""
    check_endpoint(args.router)
    check_name(args.robot, "robot name")
    return radii(args.params)


def start_live(program: str, args: argparse.Namespace,
               check: Callable[[argparse.Namespace], None] = lambda args: None,
               ) -> tuple[tuple[float, float], ZenohSettings, threading.Event] | None:
    """The start jde view and jde record share: the arguments of
    :func:`checked_live_arguments` and those ``check`` checks, the Zenoh settings, logging
    and the stop event SIGINT / SIGTERM set. Returns the radii, the settings and that event;
    None, having printed the one-line error, for bad input."""
    try:
        sizes = checked_live_arguments(args)
        check(args)
        settings = settings_from_args(args)
    except (ValueError, parameters.ParameterError) as error:
        print(f"{program}: error: {error}", file=sys.stderr)
        return None
    setup_logging(program.replace(" ", "."), args.verbose)
    return sizes, settings, stop_on_signals()


class Trail:
    """Where the robot went, one point per TRAIL_STEP, each tagged with the schema that was
    driving (the paper's Fig. 5 colours). ``epoch`` changes whenever it is cleared, so a
    reader holding an index knows its index is void."""

    def __init__(self, step: float = TRAIL_STEP) -> None:
        self.step = step
        self.points: list[tuple[float, float, int]] = []  # (x m, y m, owner index)
        self.owners: list[str] = []
        self.epoch = 0

    def clear(self) -> None:
        self.points = []
        self.epoch += 1

    def add(self, x: float, y: float, owner: str) -> bool:
        """Extend the trail; True when a point was added."""
        if owner not in self.owners:
            self.owners.append(owner)
        index = self.owners.index(owner)
        if self.points:
            last_x, last_y, last_owner = self.points[-1]
            if last_owner == index and math.hypot(x - last_x, y - last_y) < self.step:
                return False
        self.points.append((x, y, index))
        if len(self.points) > TRAIL_MAX:
            self.points = self.points[::2]
            self.epoch += 1
        return True


@dataclass
class SchemaRow:
    """One line of the schema tree as shown: the runtime's view merged with live messages."""

    name: str
    kind: str
    state: str
    parent: str
    period: float
    alive: bool
    iterations: int
    last_stamp: float  # s sim, -1 never
    last_duration_s: float
    preconditions: bool
    age_s: float | None  # s sim since the last iteration, None = never iterated
    flags: list[str] = field(default_factory=list)  # "DEAD", "STALE"

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "kind": self.kind.lower(), "state": self.state,
                "parent": self.parent, "period": self.period, "alive": self.alive,
                "iterations": self.iterations, "last_stamp": self.last_stamp,
                "last_ms": round(self.last_duration_s * 1000.0, 2),
                "preconditions": self.preconditions,
                "age_s": None if self.age_s is None else round(self.age_s, 3),
                "flags": self.flags}


@dataclass
class Snapshot:
    """Everything a frame shows, decoded, at one instant."""

    wall: float
    clock: Clock | None
    pose: Pose | None
    scan: LaserScan | None
    intruder: Pose | None
    movers: MoverStates | None
    status: NavigationStatus | None
    stats: SimStats | None
    tree: list[SchemaRow]
    motor_owner: str
    last_sample_wall: float  # time.time() of the newest sample, 0 = none yet
    vff_params: dict[str, Any]

    @property
    def security(self) -> dict[str, Any] | None:
        """VFF's security rectangle to draw (:func:`security_rectangle`)."""
        return security_rectangle(self.vff_params, next(
            (row.state for row in self.tree if row.name == "vff"), ""))

    @functools.cached_property
    def body(self) -> tuple[float, list[list[float]]] | None:
        """The robot to draw (:func:`described_body`)."""
        return described_body(self.vff_params)


def _decode(message_type: type[Message], raw: bytes | None) -> Any:
    if raw is None:
        return None
    try:
        return message_type.decode(raw)
    except MalformedMessage:
        return None


def _locked_unless_none(
        setter: Callable[[LiveState, T], None]) -> Callable[[LiveState, T | None], None]:
    """A setter of a query result or decoded payload: it runs under the state's lock, and not
    at all for None (no reply, or a payload that did not decode)."""
    @functools.wraps(setter)
    def set_value(state: LiveState, value: T | None) -> None:
        if value is not None:
            with state._lock:
                setter(state, value)
    return set_value


class LiveState:
    """Thread-safe latest state of one robot's stack."""

    def __init__(self, keys: Keys) -> None:
        self.keys = keys
        self._lock = threading.Lock()
        self._latest: dict[str, bytes] = {}
        self._reports: dict[str, bytes] = {}
        self._states: dict[str, StateChange] = {}
        self._alive: dict[str, bool] = {}  # schema name → liveliness token present
        self.trail = Trail()
        self.pose: Pose | None = None
        self.status: NavigationStatus | None = None
        self.grid: OccupancyGrid | None = None
        self.gradient: GradientField | None = None
        self.tree: TreeReply | None = None
        self.map_serial = 0  # changes with every new map (the page redraws its background)
        self.field_serial = 0  # changes with every new or cleared gradient field
        self.run: int | None = None  # Clock.run: the simulator's reset counter
        self.map_wanted = True  # the map should be (re)queried
        self.last_sample_wall = 0.0
        self.samples = 0
        self._prefix_state = f"{keys.prefix}/state/"
        self._stimulus = keys.stimulus("gradient")
        self._navigation_status = keys.schema_status("navigation")

    # --- Zenoh side: called from callbacks, cheap ---------------------------------------------
    def feed(self, key: str, raw: bytes) -> None:
        keys = self.keys
        self.last_sample_wall = time.time()
        self.samples += 1
        if key == keys.pose:
            self._on_pose(_decode(Pose, raw))
        elif key == keys.clock:
            self._on_clock(_decode(Clock, raw), raw)
        elif key == self._navigation_status:
            self._on_status(_decode(NavigationStatus, raw))
        elif key.startswith(self._prefix_state):
            change = _decode(StateChange, raw)
            if change is not None:
                with self._lock:
                    self._states[change.name] = change
        elif key == self._stimulus:
            self.set_gradient(_decode(GradientField, raw))
        else:
            schema = keys.schema_of(key)
            if schema is not None and key == keys.schema_report(schema):
                self._reports[schema] = raw
            else:
                self._latest[key] = raw

    def set_alive(self, key: str, alive: bool) -> None:
        """A liveliness token of this robot appeared or went."""
        schema = self.keys.schema_of(key)
        if schema is not None:
            with self._lock:
                self._alive[schema] = alive
        elif key == self.keys.sim_alive and alive:
            self.map_wanted = True  # a (re)started simulator may hold another map

    @_locked_unless_none
    def _on_pose(self, pose: Pose) -> None:
        previous = self.pose
        if previous is not None and pose.stamp + 1e-6 < previous.stamp:
            self.trail.clear()  # sim time went back: a reset or a restarted simulator
        self.pose = pose
        self.trail.add(pose.x, pose.y, pose.controller)

    def _on_clock(self, clock: Clock | None, raw: bytes) -> None:
        if clock is None:  # validated like every other payload: a malformed one is dropped
            return
        run = clock.run
        if run != self.run:
            with self._lock:
                if self.run is not None:
                    self.trail.clear()
                    self._clear_field()
                    self._reports.clear()  # their stamps are of the old run's clock
                self.run = run
                self.map_wanted = True
        self._latest[self.keys.clock] = raw

    @_locked_unless_none
    def _on_status(self, status: NavigationStatus) -> None:
        previous = self.status
        if previous is not None and status.goal_id and status.goal_id != previous.goal_id:
            self.trail.clear()  # Fig. 5 shows one run
            if self.gradient is not None and self.gradient.goal_id != status.goal_id:
                self._clear_field()
        self.status = status

    # --- query results (the source's thread) ----------------------------------------------
    @_locked_unless_none
    def set_grid(self, grid: OccupancyGrid) -> None:
        old = self.grid
        self.map_wanted = False
        if old is None or (old.name, old.version) != (grid.name, grid.version):
            self.grid = grid
            self.map_serial += 1

    @_locked_unless_none
    def set_gradient(self, gradient: GradientField) -> None:
        old = self.gradient
        if old is None or old.goal_id != gradient.goal_id or old.field != gradient.field:
            self.gradient = gradient
            self.field_serial += 1

    def _clear_field(self) -> None:
        if self.gradient is not None:
            self.gradient = None
            self.field_serial += 1

    @_locked_unless_none
    def set_tree(self, tree: TreeReply) -> None:
        self.tree = tree
        # The tree is the reference now: older live changes would hide its news.
        self._states.clear()
        for info in tree.schemas:
            self._alive.setdefault(info.name, info.alive)

    def trail_since(self, epoch: int, index: int) -> tuple[int, int, list, list[str]]:
        """(epoch, start, points, owners): the trail points from ``index`` on, or all of them
        (start 0) when the trail was cleared since ``epoch``."""
        with self._lock:
            trail = self.trail
            start = index if epoch == trail.epoch and 0 <= index <= len(trail.points) else 0
            return trail.epoch, start, trail.points[start:], list(trail.owners)

    def wants_gradient(self) -> bool:
        """A field should be on show but is not (the view started in the middle of a run)."""
        status = self.status
        return (status is not None and status.phase == "driving"
                and (self.gradient is None or self.gradient.goal_id != status.goal_id))

    # --- drawing side ---------------------------------------------------------------------
    def snapshot(self) -> Snapshot:
        latest = dict(self._latest)
        clock = _decode(Clock, latest.get(self.keys.clock))
        with self._lock:
            tree, states, alive = self.tree, dict(self._states), dict(self._alive)
            pose, status = self.pose, self.status
        reports = {name: _decode(IterationReport, raw) for name, raw in
                   list(self._reports.items())}
        rows = schema_rows(tree, states, reports, alive, clock.stamp if clock else None)
        vff = next((info.params for info in tree.schemas if info.name == "vff"), {}) \
            if tree else {}
        return Snapshot(
            wall=time.time(), clock=clock, pose=pose,
            scan=_decode(LaserScan, latest.get(self.keys.laser)),
            intruder=_decode(Pose, latest.get(self.keys.intruder_pose)),
            movers=_decode(MoverStates, latest.get(self.keys.movers)),
            status=status, stats=_decode(SimStats, latest.get(self.keys.sim_stats)),
            tree=rows, motor_owner=tree.motor_owner if tree else "",
            last_sample_wall=self.last_sample_wall, vff_params=dict(vff))


def schema_rows(tree: TreeReply | None, states: dict[str, StateChange],
                reports: dict[str, IterationReport | None], alive: dict[str, bool],
                now: float | None) -> list[SchemaRow]:
    """The tree as rows, parents before their children, with live states, iteration counts
    and ages (sim seconds against ``now``, the latest sim clock) and DEAD / STALE flags."""
    infos = {info.name: info for info in tree.schemas} if tree else {}
    names = sorted(set(infos) | set(states))
    rows: dict[str, SchemaRow] = {}
    for name in names:
        info, change, report = infos.get(name), states.get(name), reports.get(name)
        row = SchemaRow(
            name=name, kind=(change.kind if change else info.kind),
            state=(change.state if change else info.state),
            parent=(change.parent if change else info.parent), period=info.period if info else 0.0,
            alive=alive.get(name, info.alive if info else True),
            iterations=info.iterations if info else 0,
            last_stamp=info.last_iteration_stamp if info else -1.0,
            last_duration_s=info.last_duration_s if info else 0.0,
            preconditions=info.preconditions if info else False, age_s=None)
        if report is not None and report.stamp >= row.last_stamp:
            row.iterations, row.last_stamp = report.iteration, report.stamp
            row.last_duration_s, row.preconditions = report.duration_s, report.preconditions
        if now is not None and row.last_stamp >= 0:
            row.age_s = max(0.0, now - row.last_stamp)
        if not row.alive:
            row.flags.append("DEAD")
        elif row.state != "SLEPT" and row.period > 0 and (
                row.age_s is None or row.age_s > max(STALE_PERIODS * row.period, STALE_MIN_S)):
            row.flags.append("STALE")
        rows[name] = row
    return order_rows(list(rows.values()))


def order_rows(rows: list[SchemaRow]) -> list[SchemaRow]:
    """Depth-first: each parent followed by its children (alphabetical), orphans as roots."""
    names = {row.name for row in rows}
    children: dict[str, list[SchemaRow]] = {}
    for row in rows:
        children.setdefault(row.parent if row.parent in names else "", []).append(row)
    ordered: list[SchemaRow] = []
    seen: set[str] = set()

    def visit(parent: str) -> None:
        for row in sorted(children.get(parent, []), key=lambda r: r.name):
            if row.name not in seen:
                seen.add(row.name)
                ordered.append(row)
                visit(row.name)

    visit("")
    ordered += [row for row in rows if row.name not in seen]  # a parent cycle
    return ordered
