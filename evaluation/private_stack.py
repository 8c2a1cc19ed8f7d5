"""One private stack of an evaluation (its own router on a free port, its supervisor, its
Evaluation) and the plan every such stack of one evaluation shares."""

from __future__ import annotations

import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bringup import secure
from bringup.composition import PRELOAD, StackOptions, stack_specs
from evaluation.outcome import (
    ProgressBar,
)
from evaluation.stack_evaluation import Evaluation
from jde_runtime.security import acl
from jde_runtime.transport.zenoh_session import ZenohSettings
from navigation.footprint import Footprint
from simulator.scenario import Scenario
from supervisor.supervision import Supervisor

OnRecord = Callable[[int, dict[str, Any]], None]


@dataclass(frozen=True)
class StackPlan:
    """What every private stack of one evaluation shares (picklable, for Dask workers)."""

    robot: str
    lockstep: bool
    rate: float
    params: str | None
    verbose: bool
    footprint: Footprint  # the body: the scenario file's, else the parameters'
    body: dict[str, Any]  # the scenario file's robot: section, for every process
    goal_timeout_s: float  # s sim, Navigation's own limit beyond every scenario's
    router: str | None = None  # one stack only: its router endpoint (default a free port)
    secrets: str | None = None  # `jde secrets` directory: each process under its role
    maps: tuple[str, ...] = ()  # the directories of the scenarios' maps (the simulator's --maps)


def free_endpoint() -> str:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{probe.getsockname()[1]}"


class PrivateStack:
    """One stack of its own and the Evaluation that drives it (a context manager)."""

    def __init__(self, plan: StackPlan, robot: str, work_dir: Path, first_map: str | None,
                 stop: threading.Event, png_dir: Path | None = None,
                 log_dir: Path | None = None, record_dir: Path | None = None) -> None:
        self.router = plan.router or free_endpoint()
        trace_dir = work_dir / "traces"
        options = StackOptions(
            router=self.router, robot=robot, map=first_map, rate=plan.rate,
            params=plan.params, verbose=plan.verbose, lockstep=plan.lockstep, body=plan.body,
            maps=plan.maps, schema_params={"navigation": [f"trace_dir={trace_dir}",
                                          f"goal_timeout_s={plan.goal_timeout_s}"]})
        specs = stack_specs(options)
        if plan.secrets:
            specs = secure.secure_specs(specs, plan.secrets)
        self.supervisor = Supervisor(specs, output=None, log_dir=log_dir or work_dir / "logs",
                                     vouchers=secure.vouchers(specs) if plan.secrets else None,
                                     preload=(PRELOAD,))
        # jde-eval itself is the evaluator: the role that may reset the simulator.
        settings = secure.as_role(ZenohSettings(router=self.router, robot=robot), plan.secrets,
                                  acl.SIM_CONTROL_ROLE)
        self.evaluation = Evaluation(settings, self.supervisor, plan.footprint, png_dir,
                                     stop)
        self.evaluation.record_dir = record_dir
        self.keep_logs = log_dir is not None

    def __enter__(self) -> PrivateStack:
        self.supervisor.start()
        try:
            self.evaluation.open()
        except BaseException:
            self.supervisor.stop()
            raise
        return self

    def __exit__(self, *_exc: object) -> None:
        try:
            self.evaluation.close()
        finally:
            self.supervisor.stop()

    def evaluate(self, scenario: Scenario, index: int,
                 bar: ProgressBar | None = None) -> dict[str, Any]:
        return self.evaluation.evaluate(scenario, index, bar)

    def last_words(self) -> str:
        """The last output lines of every process (for a failure report)."""
        return "\n".join(f"--- last output of {child.name}:\n" + "\n".join(
            list(child.tail)[-8:]) for child in self.supervisor.children)
