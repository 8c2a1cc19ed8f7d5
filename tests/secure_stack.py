"""A secure stack for the security tests, attacked from outside.

Credentials are made per stack with ``jde secrets``' own code (nothing is committed), the
runtime hosts the router on a free loopback port with the users file (so the ACL is on), every
process runs under its own role, and a test opens sessions under any role, or none, to attack.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path

import zenoh

from harness.processes import Processes, free_port
from jde_runtime.security.credentials import USERS_FILE, create, role_environment
from jde_runtime.transport.zenoh_session import ZenohSettings, make_config, open_session
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import MotorCommand, TreeReply
from robot_interface.messages import Pose
from schemas import SCHEMAS
from simulator.sim_messages import SimReply, SimReset
from tests.conftest import REPO, wait_until

ROBOT = "robot"
START = (1.5, 1.5, 0.0)  # start_navigation_stack's small map: the west room
GOAL = (8.0, 4.0)  # the east room, through the door


class SecureStack:
    """Processes of one secure stack and the attacker's (or operator's) sessions."""

    def __init__(self, root: Path, extra_schemas: tuple[str, ...] = (),
                 scheme: str = "tcp") -> None:
        self.secrets = root / "secrets"
        create(self.secrets, extra_schemas)
        self.logs = root / "logs"
        self.logs.mkdir()
        self.endpoint = f"{scheme}/127.0.0.1:{free_port()}"
        self.processes = Processes(self.endpoint, ROBOT, self.logs)
        self.keys = Keys(ROBOT)
        self._sessions: list[zenoh.Session] = []

    def lane(self, role: str) -> Keys:
        """The keys as ``role`` uses them: the tree asked on its role's own lane, which a
        flood of the common key by another role cannot starve."""
        return Keys(ROBOT, role)

    def env(self, role: str) -> dict[str, str]:
        return role_environment(self.secrets, role)

    def start(self, label: str, module: str, *args: str, role: str,
              env: dict[str, str] | None = None) -> object:
        return self.processes.start(label, module, *args, env={**self.env(role), **(env or {})})

    def start_runtime(self, env: dict[str, str] | None = None) -> object:
        """The runtime hosting the router, with the users (hence the ACL)."""
        return self.start("runtime", "jde_runtime.transport.runtime_service", role="runtime",
                          env={"JDE_ZENOH_USERS": str(self.secrets / USERS_FILE), **(env or {})})

    def settings(self, role: str | None) -> ZenohSettings:
        if role is None:
            return ZenohSettings(router=self.endpoint, robot=ROBOT)
        env = self.env(role)
        return ZenohSettings(router=self.endpoint, robot=ROBOT, user=env["JDE_ZENOH_USER"],
                             password=env["JDE_ZENOH_PASSWORD"])

    def session(self, role: str | None, wait_s: float = 30.0) -> zenoh.Session:
        """A session under ``role``'s credentials (waits for the router to be up)."""
        session = open_session(self.settings(role), wait_s=wait_s)
        self._sessions.append(session)
        return session

    def try_open(self, settings: ZenohSettings) -> zenoh.Session | None:
        """One attempt to open ``settings``' session: None when the router refuses it."""
        try:
            session = zenoh.open(make_config(settings, timeout_ms=1500))
        except zenoh.ZError:
            return None
        self._sessions.append(session)
        return session

    def close(self) -> None:
        for session in self._sessions:
            session.close()
        self._sessions.clear()
        self.processes.stop_all()

    def log(self, label: str) -> str:
        return self.processes.log(label)

    def ctl(self, *args: str, timeout: float = 150) -> subprocess.CompletedProcess:
        """``jde-ctl ARGS`` as the operator, run to its end (output captured)."""
        env = dict(os.environ, PYTHONPATH=str(REPO), JDE_ROUTER=self.endpoint, JDE_ROBOT=ROBOT,
                   **self.env("operator"))
        return subprocess.run([sys.executable, "-m", "operator_tools.ctl", *args], cwd=REPO,
                              env=env, capture_output=True, text=True, timeout=timeout)

    def ctl_goal(self, goal: tuple[float, float] = GOAL) -> subprocess.CompletedProcess:
        """``jde-ctl goal X Y --wait`` as the operator."""
        return self.ctl("goal", str(goal[0]), str(goal[1]), "--wait", "--timeout", "90")

    def reset(self, session: zenoh.Session, pose: tuple[float, float, float] = START,
              ) -> list[SimReply]:
        """The simulator's replies to a reset of the robot to ``pose`` asked by ``session``."""
        return [SimReply.decode(r.ok.payload.to_bytes())
                for r in session.get(self.keys.sim_control,
                                     payload=SimReset(pose=list(pose)).encode(), timeout=3.0)
                if r.ok is not None]


class PoseWatch:
    """The robot's latest pose, as an observer sees it."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self.latest: Pose | None = None
        self._lock = threading.Lock()
        self._subscriber = session.declare_subscriber(keys.pose, self._receive)

    def _receive(self, sample: zenoh.Sample) -> None:
        pose = Pose.decode(sample.payload.to_bytes())
        with self._lock:
            self.latest = pose

    def now(self, timeout: float = 10.0) -> Pose:
        return wait_until(lambda: self.latest, timeout, what="a robot pose")

    def after(self, stamp: float, timeout: float = 10.0) -> Pose:
        """The first pose with a sim stamp beyond ``stamp``."""
        return wait_until(lambda: (p := self.latest) is not None and p.stamp > stamp and p,
                          timeout, what=f"a pose after sim t {stamp:.2f}")


def moved(before: Pose, after: Pose) -> float:
    return math.hypot(after.x - before.x, after.y - before.y)


def drive_for(session: zenoh.Session, key: str, seconds: float, v: float = 1.0,
              source: str = "attacker") -> int:
    """Publish MotorCommand(v) on ``key`` at 20 Hz for ``seconds``; return how many."""
    sent = 0
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        session.put(key, MotorCommand(v=v, w=0.0, source=source).encode())
        sent += 1
        time.sleep(0.05)
    return sent


def tree(session: zenoh.Session, keys: Keys, timeout: float = 2.0) -> TreeReply | None:
    for reply in session.get(keys.tree, timeout=timeout):
        if reply.ok is not None:
            return TreeReply.decode(reply.ok.payload.to_bytes())
    return None


def counting_queryable(session: zenoh.Session, key: str,
                       answer: Callable[[zenoh.Query], None]) -> list[float]:
    """Declare a rogue queryable on ``key``; return the list its queries are logged to."""
    heard: list[float] = []

    def handle(query: zenoh.Query) -> None:
        heard.append(time.monotonic())
        answer(query)

    session.declare_queryable(key, handle)
    return heard


TOYS = "harness.toy_schemas"


def start_toy_hierarchy(secure: SecureStack, directory: Path, kids: tuple[str, ...],
                        speeds: dict[str, float] | None = None,
                        arbitration_delay_s: float = 0.0) -> None:
    """A toy parent (its own role) whose children ``kids`` (each its own role) are READY from
    the start, ``speeds`` their V, every schema at a 50 ms period on the wall clock; the
    parent answers each arbitration ``arbitration_delay_s`` late."""
    secure.start("parent", "jde_runtime.transport.schema_cli", "parent", "--class",
                 f"{TOYS}:ToyParent",
                 "--clock", "wall", "--param", "period=0.05",
                 "--param", f"children={','.join(kids)}", "--param",
                 f"priority={','.join(kids)}", "--param",
                 f"arbitration_delay_s={arbitration_delay_s:g}", role="parent")
    for kid in kids:
        ready = directory / f"{kid}.ready"
        ready.touch()
        speed = ("--param", f"v={speeds[kid]}") if speeds and kid in speeds else ()
        secure.start(kid, "jde_runtime.transport.schema_cli", kid, "--class", f"{TOYS}:ToyChild",
                     "--clock", "wall", "--param", "period=0.05",
                     "--param", f"ready_file={ready}", *speed, role=kid)


def start_navigation_stack(secure: SecureStack, rate: float, alive_within_s: float,
                           schema_args: Mapping[str, tuple[str, ...]] | None = None) -> None:
    """The runtime, the simulator (small map, at ``rate``) and every registered schema (with
    its ``schema_args``), each under its own role; returns once the runtime knows them all
    alive (the test fails after ``alive_within_s``)."""
    secure.start_runtime()
    secure.start("sim", "simulator.sim_service", "--map", "small", "--rate", f"{rate:g}",
                 role="sim")
    for name in SCHEMAS:
        secure.start(name, "jde_runtime.transport.schema_cli", name, "--clock", "sim",
                     *(schema_args or {}).get(name, ()), role=name)
    observer = secure.session("observer")
    wait_until(lambda: (t := tree(observer, secure.lane("observer"))) is not None
               and set(SCHEMAS) <= {s.name for s in t.schemas if s.alive}, alive_within_s,
               interval=0.2, what="every schema alive in the secure stack")
