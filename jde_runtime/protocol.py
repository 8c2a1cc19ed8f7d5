"""Every key expression and every message type of jde-nav. Nothing else builds keys.

All keys live under ``jde/<robot>/``, so several robots can share one router. Units: metres,
radians, seconds; ``stamp`` fields are simulator time in seconds unless named ``wall_*``.
Arrays travel as raw little-endian bytes with their shape beside them, never as lists of
floats (see :func:`pack_array` / :func:`unpack_array`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from jde_runtime.states import SchemaKind, SchemaState
from jde_runtime.wire import (
    ANGLE,
    COORD,
    COUNT,
    SPEED,
    STAMP,
    WALL,
    Message,
    ParamsDict,
    checked_field,
)

ROOT = "jde"
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$")
OPERATOR = ""
"""The requester name of a human operator or tool (jde-ctl): the parent of root schemas."""

_STATES = [state.value for state in SchemaState]
_KINDS = [kind.value for kind in SchemaKind]


def check_name(name: str, what: str = "name") -> str:
    """Return ``name`` if it is a valid robot or schema name (it becomes a key chunk)."""
    if not isinstance(name, str) or not NAME_PATTERN.match(name):
        raise ValueError(f"invalid {what} {name!r}: use letters, digits, '-' or '_' (max 64)")
    return name


class Keys:
    """Key expressions of one robot's namespace."""

    def __init__(self, robot: str, role: str | None = None) -> None:
        self.robot = check_name(robot, "robot name")
        self.prefix = f"{ROOT}/{self.robot}"
        self.role = check_name(role, "role") if role else None  # this process's, if it has one

    @classmethod
    def any_robot(cls) -> Keys:
        """Keys of every robot at once (``jde/*/...``): the patterns of the router's ACL."""
        keys = cls.__new__(cls)
        keys.robot, keys.prefix, keys.role = "*", f"{ROOT}/*", None
        return keys

    @property
    def everything(self) -> str:
        """Every key of this robot (monitoring and tests)."""
        return f"{self.prefix}/**"

    # --- schema processes <-> runtime -------------------------------------------------
    def schema_alive(self, name: str) -> str:
        """Liveliness token held by a schema process while it runs."""
        return f"{self.prefix}/schema/{check_name(name)}/alive"

    def schema_describe(self, name: str) -> str:
        """Queryable on a schema process: replies a :class:`SchemaDescription`."""
        return f"{self.prefix}/schema/{check_name(name)}/describe"

    def schema_command(self, name: str) -> str:
        """Runtime → schema: :class:`SchemaCommand` (state and modulation)."""
        return f"{self.prefix}/schema/{check_name(name)}/command"

    def schema_report(self, name: str) -> str:
        """Schema → runtime: :class:`IterationReport` after every iteration."""
        return f"{self.prefix}/schema/{check_name(name)}/report"

    def schema_arbitrate(self, name: str) -> str:
        """Queryable on a parent: :class:`ArbitrationRequest` → :class:`ArbitrationReply`."""
        return f"{self.prefix}/schema/{check_name(name)}/arbitrate"

    def schema_motors(self, name: str) -> str:
        """Schema → runtime: :class:`MotorCommand`, forwarded only for the motor owner."""
        return f"{self.prefix}/schema/{check_name(name)}/motors"

    def schema_status(self, name: str) -> str:
        """A schema's own progress output (e.g. :class:`NavigationStatus`)."""
        return f"{self.prefix}/schema/{check_name(name)}/status"

    def schema_trace(self, name: str) -> str:
        """Queryable on a schema that records runs: replies a :class:`RunTrace`."""
        return f"{self.prefix}/schema/{check_name(name)}/trace"

    def schema_hello(self, name: str) -> str:
        """Schema → runtime, once at start: :class:`~jde_runtime.identity.SchemaHello` (a
        second process under a live name holds no new liveliness token: this reveals it)."""
        return f"{self.prefix}/schema/{check_name(name)}/hello"

    def schema_refused(self, name: str) -> str:
        """Runtime → schema: :class:`~jde_runtime.identity.SchemaRefusal` (an impostor exits)."""
        return f"{self.prefix}/schema/{check_name(name)}/refused"

    def schema_request(self, name: str) -> str:
        """Schema ``name`` → runtime: its :class:`ActivationRequest` (one key per requester,
        so the router's ACL lets each schema speak only for itself)."""
        return f"{self.prefix}/runtime/request/{check_name(name)}"

    def any_schema(self, leaf: str) -> str:
        """``.../schema/*/<leaf>``: one leaf key of every schema."""
        return f"{self.prefix}/schema/*/{leaf}"

    def schema_iterate(self, name: str) -> str:
        """Lockstep, runtime → schema: :class:`IterateNow` (iterate at this sim instant)."""
        return f"{self.prefix}/schema/{check_name(name)}/iterate"

    def schema_iterated(self, name: str) -> str:
        """Lockstep, schema → runtime: :class:`IterationDone`, after the iteration's outputs."""
        return f"{self.prefix}/schema/{check_name(name)}/iterated"

    @property
    def any_schema_alive(self) -> str:
        return f"{self.prefix}/schema/*/alive"

    @property
    def any_schema_report(self) -> str:
        return f"{self.prefix}/schema/*/report"

    @property
    def any_schema_motors(self) -> str:
        return f"{self.prefix}/schema/*/motors"

    def schema_of(self, key: str) -> str | None:
        """The schema name in a ``.../schema/<name>/...`` key of this robot, else None."""
        parts = str(key).split("/")
        if len(parts) == 5 and parts[:3] == [ROOT, self.robot, "schema"]:
            return parts[3] if NAME_PATTERN.match(parts[3]) else None
        return None

    def stimulus(self, name: str) -> str:
        """A perceptive schema's stimulus (published, and queryable for the latest one)."""
        return f"{self.prefix}/stimulus/{check_name(name)}"

    @property
    def any_stimulus(self) -> str:
        return f"{self.prefix}/stimulus/*"

    # --- runtime service ------------------------------------------------------------------
    @property
    def runtime_alive(self) -> str:
        return f"{self.prefix}/runtime/alive"

    @property
    def runtime_request(self) -> str:
        """Operator → runtime: :class:`ActivationRequest` (wake, sleep, modulate) with
        requester "" (schemas use :meth:`schema_request`)."""
        return f"{self.prefix}/runtime/request"

    @property
    def any_runtime_request(self) -> str:
        """The operator's request key and every schema's (``runtime/request/**``)."""
        return f"{self.prefix}/runtime/request/**"

    def requester_of(self, key: str) -> str | None:
        """The requester a request key speaks for: OPERATOR ("") for :attr:`runtime_request`,
        the schema name for :meth:`schema_request`, None for anything else."""
        key = str(key)
        if key == self.runtime_request:
            return OPERATOR
        head, _, name = key.rpartition("/")
        return name if head == self.runtime_request and NAME_PATTERN.match(name) else None

    @property
    def runtime_tree(self) -> str:
        """Queryable on the runtime: replies a :class:`TreeReply`."""
        return f"{self.prefix}/runtime/tree"

    def tree_of(self, role: str) -> str:
        """``role``'s own lane of the tree (jde_runtime/query_budget.py)."""
        return f"{self.runtime_tree}/{check_name(role)}"

    @property
    def tree(self) -> str:
        """The tree as this process asks it: on its role's lane, or on the common key without
        a role (the plain stack)."""
        return self.tree_of(self.role) if self.role else self.runtime_tree

    def state(self, name: str) -> str:
        """Runtime → all: :class:`StateChange` of one schema."""
        return f"{self.prefix}/state/{check_name(name)}"

    @property
    def any_state(self) -> str:
        return f"{self.prefix}/state/*"

    @property
    def motors(self) -> str:
        """Runtime → simulator/robot: the gated :class:`MotorCommand` stream."""
        return f"{self.prefix}/motors"

    # --- simulator ------------------------------------------------------------------------
    @property
    def laser(self) -> str:
        return f"{self.prefix}/sensors/laser"

    @property
    def pose(self) -> str:
        return f"{self.prefix}/sensors/pose"

    @property
    def clock(self) -> str:
        return f"{self.prefix}/sim/clock"

    @property
    def collision(self) -> str:
        return f"{self.prefix}/sim/collision"

    @property
    def sim_control(self) -> str:
        """Queryable on the simulator: :class:`SimReset` → :class:`SimReply`."""
        return f"{self.prefix}/sim/control"

    @property
    def sim_resume(self) -> str:
        """Queryable on the simulator: ``SimResume`` → ``SimReply`` (end a paused reset)."""
        return f"{self.prefix}/sim/resume"

    @property
    def step_grant(self) -> str:
        """Lockstep, runtime → simulator: :class:`StepGrant` (how far the world may go)."""
        return f"{self.prefix}/motors/grant"

    @property
    def sim_alive(self) -> str:
        return f"{self.prefix}/sim/alive"

    @property
    def sim_describe(self) -> str:
        """Queryable on the simulator: replies a :class:`~jde_runtime.identity.ServiceDescription`
        (the runtime learns which process serves the map)."""
        return f"{self.prefix}/sim/describe"

    @property
    def map(self) -> str:
        """Queryable on the simulator: replies the current :class:`OccupancyGrid`."""
        return f"{self.prefix}/map"

    @property
    def intruder_motors(self) -> str:
        """The teleoperated intruder robot's :class:`MotorCommand` input."""
        return f"{self.prefix}/intruder/motors"

    @property
    def intruder_pose(self) -> str:
        return f"{self.prefix}/intruder/pose"

    @property
    def movers(self) -> str:
        """Simulator → all: :class:`MoverStates`, where the moving obstacles are (viewers)."""
        return f"{self.prefix}/sim/movers"

    @property
    def sim_stats(self) -> str:
        """Simulator → all: :class:`SimStats` (latency and rate figures), every second."""
        return f"{self.prefix}/sim/stats"


# ------------------------------------------------------------------------------------------
# Arrays
# ------------------------------------------------------------------------------------------
def pack_array(array: np.ndarray, dtype: str = "<f4") -> bytes:
    """Raw little-endian bytes of ``array`` (the shape travels in the message)."""
    return np.ascontiguousarray(array, dtype=dtype).tobytes()


def unpack_array(raw: bytes, shape: tuple[int, ...], dtype: str = "<f4") -> np.ndarray:
    """Inverse of :func:`pack_array`; raises ValueError when the size does not match."""
    expected = math.prod(shape) * np.dtype(dtype).itemsize
    if len(raw) != expected:
        raise ValueError(f"array of {len(raw)} bytes does not match shape {shape} {dtype}")
    return np.frombuffer(raw, dtype=dtype).reshape(shape)


# ------------------------------------------------------------------------------------------
# Runtime messages
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SchemaDescription(Message):
    name: str
    kind: str = checked_field(choices=_KINDS)
    period: float = checked_field(low=1e-3, high=3600.0)  # s, sim time
    params: ParamsDict = checked_field({})
    state: str = checked_field("SLEPT", choices=_STATES)
    pid: int = checked_field(0, **COUNT)
    host: str = ""
    parent: str = checked_field("", max_len=64)  # who woke it ("" = the operator, or nobody)
    suspended: bool = False  # awake when the runtime was lost: waiting for a runtime
    requires: list[str] = checked_field([], max_len=64)  # children its subtree cannot drive without
    # Identity and declared policy (jde_runtime/identity.py, jde_runtime/declarations.py):
    instance: str = checked_field("", max_len=64)  # public id of this process
    nonce: str = checked_field("", max_len=64)  # secret: attached to its reports and commands
    zid: str = checked_field("", max_len=64)  # its Zenoh session id, as it says
    started: float = checked_field(0.0, low=0.0)  # s, time.time() at process start
    operator_root: bool = True  # the operator may wake it as a root
    modulatable: ParamsDict | None = None  # name → [low, high]; None = undeclared (any)
    stimuli: list[str] = checked_field([], max_len=16)  # stimulus names it publishes
    voucher: str = checked_field("", max_len=128)  # the supervisor's (jde_runtime/vouching.py)


@dataclass(frozen=True)
class SchemaCommand(Message):
    """Runtime → schema. ``params`` holds modulation values to merge (possibly none)."""

    state: str = checked_field(choices=_STATES)
    params: ParamsDict = checked_field({})
    parent: str = ""
    seq: int = checked_field(0, **COUNT)
    lockstep: bool = False  # the runtime schedules the iterations (IterateNow), not the clock


@dataclass(frozen=True)
class IterationReport(Message):
    """Schema → runtime after each iteration of an awake schema."""

    name: str
    iteration: int = checked_field(**COUNT)
    stamp: float = checked_field(**STAMP)  # s, schema clock
    preconditions: bool = True
    state: str = checked_field("SLEPT", choices=_STATES)
    duration_s: float = checked_field(0.0, low=0.0, high=3600.0)  # wall time of the iteration
    seq: int = checked_field(0, **COUNT)  # last SchemaCommand.seq applied
    wall_time: float = checked_field(0.0, **WALL)  # s, time.time() at the preconditions


@dataclass(frozen=True)
class IterateNow(Message):
    """Lockstep, runtime → schema: iterate now, at sim instant ``stamp`` of run ``run``."""

    run: int = checked_field(**COUNT)
    stamp: float = checked_field(**STAMP)  # s, sim time (the simulator holds there)


@dataclass(frozen=True)
class IterationDone(Message):
    """Lockstep, schema → runtime: the iteration asked by :class:`IterateNow` is over and its
    outputs (report, requests, motor command) were published before this."""

    name: str
    run: int = checked_field(**COUNT)
    stamp: float = checked_field(**STAMP)
    iterated: bool = True  # False: the schema was asleep (or suspended) and did nothing
    next_stamp: float = checked_field(0.0, **STAMP)  # s sim: its next iteration on its grid


@dataclass(frozen=True)
class StepGrant(Message):
    """Lockstep, runtime → simulator: in run ``run`` the world may step while its time is
    below ``until`` (s sim); ``free``: no schema is due, it may run on."""

    run: int = checked_field(**COUNT)
    until: float = checked_field(0.0, **STAMP)
    free: bool = False


@dataclass(frozen=True)
class ActivationRequest(Message):
    """Parent (or operator, requester "") → runtime."""

    requester: str = checked_field(max_len=64)
    target: str = checked_field(max_len=64)
    action: str = checked_field(choices=["wake", "sleep", "modulate"])
    params: ParamsDict = checked_field({})


@dataclass(frozen=True)
class StateChange(Message):
    name: str
    state: str = checked_field(choices=_STATES)
    kind: str = checked_field(choices=_KINDS)
    parent: str = ""
    reason: str = ""
    wall_time: float = checked_field(0.0, **WALL)  # s, time.time() at the runtime's decision
    seq: int = checked_field(0, **COUNT)


@dataclass(frozen=True)
class ArbitrationRequest(Message):
    parent: str
    ready: list[str] = checked_field([], max_len=256)
    awake: list[str] = checked_field([], max_len=256)


@dataclass(frozen=True)
class ArbitrationReply(Message):
    winner: str = ""  # "" = none of them


@dataclass(frozen=True)
class SchemaInfo(Message):
    name: str
    kind: str = checked_field(choices=_KINDS)
    state: str = checked_field(choices=_STATES)
    parent: str = ""
    period: float = checked_field(0.0, low=0.0, high=3600.0)  # s
    alive: bool = True
    iterations: int = checked_field(0, **COUNT)
    last_iteration_stamp: float = checked_field(-1.0, low=-1.0, high=STAMP["high"])  # -1 = never
    last_iteration_wall: float = checked_field(-1.0, low=-1.0, high=WALL["high"])  # -1 = never
    last_duration_s: float = checked_field(0.0, low=0.0, high=3600.0)
    params: ParamsDict = checked_field({})
    preconditions: bool = False
    zid: str = ""  # Zenoh session id of the process that owns the name
    pid: int = 0
    host: str = ""
    stale: bool = False  # awake and alive, but its iteration reports stopped
    restarts: int = checked_field(0, **COUNT)  # times its process came back


@dataclass(frozen=True)
class ServiceOwner(Message):
    """Who may answer queries on ``key``: the Zenoh session ``zid`` of process ``name``."""

    key: str = checked_field(max_len=512)
    zid: str = checked_field(max_len=64)
    name: str = ""
    # Sensor keys: the Ed25519 public key its samples are signed under (sensor_signing.py).
    public_key: str = checked_field("", max_len=64)


@dataclass(frozen=True)
class TreeReply(Message):
    schemas: list[SchemaInfo] = checked_field([], max_len=1024)
    motor_owner: str = ""
    dropped_messages: int = checked_field(0, **COUNT)
    motors_held: str = checked_field("", max_len=1000)  # why nobody drives although one would
    owners: list[ServiceOwner] = checked_field([], max_len=4096)
    refused: int = 0  # messages and processes refused for their identity
    MAX_BYTES = 4 * 1024 * 1024


# ------------------------------------------------------------------------------------------
# Motors, sensors and simulator
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MotorCommand(Message):
    v: float = checked_field(low=-10.0, high=10.0)  # m/s, forward
    w: float = checked_field(low=-20.0, high=20.0)  # rad/s, counter-clockwise
    source: str = ""  # schema name that computed it
    stamp: float = checked_field(0.0, **STAMP)  # s, sim time of the sensor data used
    seq: int = checked_field(0, **COUNT)  # laser seq the command was computed from, 0 = none


@dataclass(frozen=True)
class Clock(Message):
    stamp: float = checked_field(**STAMP)  # s, sim time
    rate: float = checked_field(1.0, low=0.0, high=1e6)  # measured sim s per wall s
    run: int = checked_field(0, **COUNT)  # increments at every reset
    held: bool = False  # lockstep: the simulator waits here for the runtime's StepGrant


@dataclass(frozen=True)
class LaserScan(Message):
    stamp: float = checked_field(**STAMP)
    seq: int = checked_field(**COUNT)
    angle_min: float = checked_field(low=-7.0, high=7.0)  # rad, robot frame, 0 = ahead
    angle_increment: float = checked_field(low=-1.0, high=1.0)  # rad
    range_max: float = checked_field(low=0.0, high=1000.0)  # m
    count: int = checked_field(low=1, high=100_000)
    ranges: bytes = checked_field(max_len=400_000)  # <f4 × count, m; range_max = no echo
    x: float = checked_field(0.0, **COORD)  # m, robot pose at the scan (world frame)
    y: float = checked_field(0.0, **COORD)
    theta: float = checked_field(0.0, **ANGLE)
    MAX_BYTES = 512 * 1024

    def ranges_array(self) -> np.ndarray:
        """The ranges (m), read-only; unpacked once per message (its check, then each user)."""
        ranges = self.__dict__.get("_ranges")
        if ranges is None:
            ranges = unpack_array(self.ranges, (self.count,))
            object.__setattr__(self, "_ranges", ranges)  # a cache, not a field: frozen holds
        return ranges

    def check(self) -> None:
        ranges = self.ranges_array()  # ValueError when the bytes do not match the count
        top = self.range_max * (1.0 + 1e-6)  # range_max itself went through float32
        # A NaN makes min and max NaN, which fails both comparisons; ±inf fails one.
        if not (ranges.min() >= 0.0 and ranges.max() <= top):
            raise ValueError(f"ranges must be finite, in [0, range_max = {self.range_max}] m")


@dataclass(frozen=True)
class Pose(Message):
    stamp: float = checked_field(**STAMP)
    x: float = checked_field(0.0, **COORD)  # m, world frame
    y: float = checked_field(0.0, **COORD)
    theta: float = checked_field(0.0, **ANGLE)  # rad
    v: float = checked_field(0.0, **SPEED)  # m/s, forward speed in the robot frame
    w: float = checked_field(0.0, **SPEED)  # rad/s
    lateral: float = checked_field(0.0, **SPEED)  # m/s, sideways slip in the robot frame
    controller: str = ""  # source of the last motor command applied
    collisions: int = checked_field(0, **COUNT)  # total since the last reset


@dataclass(frozen=True)
class Collision(Message):
    stamp: float = checked_field(**STAMP)
    count: int = checked_field(**COUNT)  # total since the last reset
    x: float = checked_field(0.0, **COORD)  # m, contact point
    y: float = checked_field(0.0, **COORD)
    other: str = ""  # "wall", "mover:<name>" or "intruder"


@dataclass(frozen=True)
class OccupancyGrid(Message):
    """Row 0 is the BOTTOM of the map (y = origin_y), unlike the image files."""

    name: str = checked_field(max_len=1000)
    version: int = checked_field(**COUNT)
    resolution: float = checked_field(low=1e-4, high=100.0)  # m per cell
    width: int = checked_field(low=1, high=100_000)  # cells (columns)
    height: int = checked_field(low=1, high=100_000)  # cells (rows)
    cells: bytes = checked_field(max_len=200_000_000)  # u1 H×W: 0 free, 1 occupied, 2 unknown
    origin_x: float = checked_field(0.0, **COORD)  # m, world position of cell (0, 0)'s
    origin_y: float = checked_field(0.0, **COORD)  #    lower-left corner
    MAX_BYTES = 256 * 1024 * 1024

    def cells_array(self) -> np.ndarray:
        return unpack_array(self.cells, (self.height, self.width), "u1")

    def check(self) -> None:
        if len(self.cells) != self.width * self.height:
            raise ValueError(f"{len(self.cells)} cells do not match {self.width}×{self.height}")
