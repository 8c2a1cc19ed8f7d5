"""Every key expression of jde-nav: nothing else builds keys.

All keys live under ``jde/<robot>/``, so several robots can share one router.
"""

from __future__ import annotations

import re

ROOT = "jde"
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$")
OPERATOR = ""
"""The requester name of a human operator or tool (jde-ctl): the parent of root schemas."""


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

    def schema_goal(self, name: str) -> str:
        """The operator's goal requests to a root schema (e.g. a ``GoalRequest``)."""
        return f"{self.prefix}/schema/{check_name(name)}/goal"

    def schema_result(self, name: str) -> str:
        """A schema's one result per goal (e.g. a ``GoalResult``)."""
        return f"{self.prefix}/schema/{check_name(name)}/result"

    def schema_trace(self, name: str) -> str:
        """Queryable on a schema that records runs: replies a :class:`RunTrace`."""
        return f"{self.prefix}/schema/{check_name(name)}/trace"

    def schema_hello(self, name: str) -> str:
        """Schema → runtime, once at start: :class:`~jde_runtime.security.identity.SchemaHello` (a
        second process under a live name holds no new liveliness token: this reveals it)."""
        return f"{self.prefix}/schema/{check_name(name)}/hello"

    def schema_refused(self, name: str) -> str:
        """Runtime → schema: :class:`~jde_runtime.security.identity.SchemaRefusal` (an
        impostor exits)."""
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
        """Queryable on the simulator: replies a
        :class:`~jde_runtime.security.identity.ServiceDescription`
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
