"""Every key expression of jde-nav: nothing else builds keys.

All keys live under ``jde/<robot>/``, so several robots can share one router.
"""

from __future__ import annotations

import re
from collections.abc import Callable

ROOT = "jde"
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$")
OPERATOR = ""
"""The requester name of a human operator or tool (jde-ctl): the parent of root schemas."""


def check_name(name: str, what: str = "name") -> str:
    """Return ``name`` if it is a valid robot or schema name (it becomes a key chunk)."""
    if not isinstance(name, str) or not NAME_PATTERN.match(name):
        raise ValueError(f"invalid {what} {name!r}: use letters, digits, '-' or '_' (max 64)")
    return name


def _key(path: str, doc: str | None = None) -> property:
    """A key of the robot's namespace, ``jde/<robot>/<path>``, read as an attribute."""
    return property(lambda keys: f"{keys.prefix}/{path}", doc=doc)


def _schema_key(leaf: str, doc: str) -> Callable[[Keys, str], str]:
    """The method giving schema ``name``'s key ``jde/<robot>/schema/<name>/<leaf>``."""
    def key(keys: Keys, name: str) -> str:
        return f"{keys.prefix}/schema/{check_name(name)}/{leaf}"
    key.__name__, key.__doc__ = f"schema_{leaf}", doc
    return key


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
    schema_alive = _schema_key("alive", "Liveliness token held by a schema process while it runs.")
    schema_describe = _schema_key(
        "describe", "Queryable on a schema process: replies a :class:`SchemaDescription`.")
    schema_command = _schema_key(
        "command", "Runtime → schema: :class:`SchemaCommand` (state and modulation).")
    schema_report = _schema_key(
        "report", "Schema → runtime: :class:`IterationReport` after every iteration.")
    schema_arbitrate = _schema_key(
        "arbitrate", "Queryable on a parent: :class:`ArbitrationRequest` → "
        ":class:`ArbitrationReply`.")
    schema_motors = _schema_key(
        "motors", "Schema → runtime: :class:`MotorCommand`, forwarded only for the motor owner.")
    schema_status = _schema_key(
        "status", "A schema's own progress output (e.g. :class:`NavigationStatus`).")
    schema_goal = _schema_key(
        "goal", "The operator's goal requests to a root schema (e.g. a ``GoalRequest``).")
    schema_result = _schema_key("result", "A schema's one result per goal (e.g. a ``GoalResult``).")
    schema_trace = _schema_key(
        "trace", "Queryable on a schema that records runs: replies a :class:`RunTrace`.")
    schema_hello = _schema_key(
        "hello", "Schema → runtime, once at start: "
        ":class:`~jde_runtime.security.identity.SchemaHello` (a second process under a live name "
        "holds no new liveliness token: this reveals it).")
    schema_refused = _schema_key(
        "refused", "Runtime → schema: :class:`~jde_runtime.security.identity.SchemaRefusal` (an "
        "impostor exits).")
    schema_iterate = _schema_key(
        "iterate", "Lockstep, runtime → schema: :class:`IterateNow` (iterate at this sim instant).")
    schema_iterated = _schema_key(
        "iterated", "Lockstep, schema → runtime: :class:`IterationDone`, after the iteration's "
        "outputs.")

    any_schema_alive = _key("schema/*/alive")
    any_schema_report = _key("schema/*/report")
    any_schema_motors = _key("schema/*/motors")

    def schema_request(self, name: str) -> str:
        """Schema ``name`` → runtime: its :class:`ActivationRequest` (one key per requester,
        so the router's ACL lets each schema speak only for itself)."""
        return f"{self.prefix}/runtime/request/{check_name(name)}"

    def any_schema(self, leaf: str) -> str:
        """``.../schema/*/<leaf>``: one leaf key of every schema."""
        return f"{self.prefix}/schema/*/{leaf}"

    def schema_of(self, key: str) -> str | None:
        """The schema name in a ``.../schema/<name>/...`` key of this robot, else None."""
        parts = str(key).split("/")
        if len(parts) == 5 and parts[:3] == [ROOT, self.robot, "schema"]:
            return parts[3] if NAME_PATTERN.match(parts[3]) else None
        return None

    def stimulus(self, name: str) -> str:
        """A perceptive schema's stimulus (published, and queryable for the latest one)."""
        return f"{self.prefix}/stimulus/{check_name(name)}"

    any_stimulus = _key("stimulus/*")

    # --- runtime service ------------------------------------------------------------------
    runtime_alive = _key("runtime/alive")
    runtime_request = _key(
        "runtime/request", "Operator → runtime: :class:`ActivationRequest` (wake, sleep, modulate) "
        "with requester \"\" (schemas use :meth:`schema_request`).")
    any_runtime_request = _key(
        "runtime/request/**", "The operator's request key and every schema's "
        "(``runtime/request/**``).")
    runtime_tree = _key("runtime/tree", "Queryable on the runtime: replies a :class:`TreeReply`.")
    any_state = _key("state/*")
    motors = _key("motors", "Runtime → simulator/robot: the gated :class:`MotorCommand` stream.")

    def requester_of(self, key: str) -> str | None:
        """The requester a request key speaks for: OPERATOR ("") for :attr:`runtime_request`,
        the schema name for :meth:`schema_request`, None for anything else."""
        key = str(key)
        if key == self.runtime_request:
            return OPERATOR
        head, _, name = key.rpartition("/")
        return name if head == self.runtime_request and NAME_PATTERN.match(name) else None

    def tree_of(self, role: str) -> str:
        """``role``'s own lane of the tree (jde_runtime/transport/query_budget.py)."""
        return f"{self.runtime_tree}/{check_name(role)}"

    @property
    def tree(self) -> str:
        """The tree as this process asks it: on its role's lane, or on the common key without
        a role (the plain stack)."""
        return self.tree_of(self.role) if self.role else self.runtime_tree

    def state(self, name: str) -> str:
        """Runtime → all: :class:`StateChange` of one schema."""
        return f"{self.prefix}/state/{check_name(name)}"

    # --- simulator ------------------------------------------------------------------------
    laser = _key("sensors/laser")
    pose = _key("sensors/pose")
    clock = _key("sim/clock")
    collision = _key("sim/collision")
    sim_control = _key(
        "sim/control", "Queryable on the simulator: :class:`SimReset` → :class:`SimReply`.")
    sim_resume = _key(
        "sim/resume", "Queryable on the simulator: ``SimResume`` → ``SimReply`` (end a paused "
        "reset).")
    step_grant = _key(
        "motors/grant", "Lockstep, runtime → simulator: :class:`StepGrant` (how far the world may "
        "go).")
    sim_alive = _key("sim/alive")
    sim_describe = _key(
        "sim/describe", "Queryable on the simulator: replies a "
        ":class:`~jde_runtime.security.identity.ServiceDescription` (the runtime learns which "
        "process serves the map).")
    map = _key("map", "Queryable on the simulator: replies the current :class:`OccupancyGrid`.")
    intruder_motors = _key(
        "intruder/motors", "The teleoperated intruder robot's :class:`MotorCommand` input.")
    intruder_pose = _key("intruder/pose")
    movers = _key(
        "sim/movers", "Simulator → all: :class:`MoverStates`, where the moving obstacles are "
        "(viewers).")
    sim_stats = _key(
        "sim/stats", "Simulator → all: :class:`SimStats` (latency and rate figures), every second.")
