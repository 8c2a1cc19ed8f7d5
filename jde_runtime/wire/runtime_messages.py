"""The framework's own messages: between schema processes and the runtime (descriptions,
commands, reports, lockstep, arbitration, the tree), the gated motor command and the
simulator's clock that schema time follows. Keys come from :class:`jde_runtime.wire.keys.Keys`.
Units: metres, radians, seconds; ``stamp`` fields are simulator time in seconds unless named
``wall_*``.
"""

from __future__ import annotations

from dataclasses import dataclass

from jde_runtime.core.states import SchemaKind, SchemaState
from jde_runtime.wire.codec import (
    COUNT,
    STAMP,
    WALL,
    Message,
    ParamsDict,
    checked_field,
)

_STATES = [state.value for state in SchemaState]
_KINDS = [kind.value for kind in SchemaKind]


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
    # Identity and declared policy (jde_runtime/security/identity.py,
    # jde_runtime/config/declarations.py):
    instance: str = checked_field("", max_len=64)  # public id of this process
    nonce: str = checked_field("", max_len=64)  # secret: attached to its reports and commands
    zid: str = checked_field("", max_len=64)  # its Zenoh session id, as it says
    started: float = checked_field(0.0, low=0.0)  # s, time.time() at process start
    operator_root: bool = True  # the operator may wake it as a root
    modulatable: ParamsDict | None = None  # name → [low, high]; None = undeclared (any)
    stimuli: list[str] = checked_field([], max_len=16)  # stimulus names it publishes
    # the supervisor's (jde_runtime/security/vouching.py)
    voucher: str = checked_field("", max_len=128)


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
class SchemaPlace(Message):
    """Where a schema stands in the tree: its state, kind and parent (the fields
    :class:`StateChange` and :class:`SchemaInfo` share)."""

    name: str
    state: str = checked_field(choices=_STATES)
    kind: str = checked_field(choices=_KINDS)
    parent: str = ""


@dataclass(frozen=True)
class StateChange(SchemaPlace):
    """Runtime → all: a schema's new place, as the runtime decided it."""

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
class SchemaInfo(SchemaPlace):
    """One schema of the runtime's tree (a :class:`TreeReply`): its place and how it runs."""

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
# Motors and the clock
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
