"""jde-eval's stacks: one private stack (own router on a free loopback port, own robot name),
and N of them side by side sharing the scenarios (``--workers``). ``--dask`` is
:mod:`services.eval_dask`; both hand each record to ``on_record(index, record)`` as it
arrives, whichever stack ran it.

A scenario's record does not depend on which stack ran it nor on what ran before it there:
each run starts from a paused reset, and in lockstep the schedule is the same whatever the
load of the machine.
"""

from __future__ import annotations

import contextlib
import queue
import socket
import sys
import tempfile
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from jde_runtime import acl
from jde_runtime.zenoh_session import ZenohSettings
from navigation.footprint import Footprint
from services import secure
from services.evaluate import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_STACK,
    Evaluation,
    Interrupted,
    ProgressBar,
    StackFailed,
)
from services.launch import StackOptions, Supervisor, stack_specs
from simulator.scenario import Scenario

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
        self.supervisor = Supervisor(specs, output=None, log_dir=log_dir or work_dir / "logs")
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


def run_workers(plan: StackPlan, scenarios: list[Scenario], workers: int, on_record: OnRecord,
                bar: ProgressBar, stop: threading.Event, png_dir: Path | None = None,
                log_dir: Path | None = None, record_dir: Path | None = None) -> int:
    """Every scenario on ``workers`` private stacks side by side (each takes the next
    scenario when it is free); EXIT_OK, or EXIT_STACK when a stack failed (the others finish
    the scenarios; a stack's running scenario goes back to the queue), EXIT_INTERRUPTED on
    a signal."""
    todo: queue.Queue[int] = queue.Queue()
    for index in range(len(scenarios)):
        todo.put(index)
    failures: list[str] = []
    lock = threading.Lock()
    workers = min(workers, len(scenarios))

    def work(number: int) -> None:
        robot = plan.robot if workers == 1 else f"{plan.robot}{number}"
        logs = log_dir / f"worker{number}" if log_dir is not None and workers > 1 else log_dir
        index: int | None = None
        with tempfile.TemporaryDirectory(prefix="jde-eval-") as scratch:
            stack: PrivateStack | None = None
            try:
                with PrivateStack(plan, robot, Path(scratch), scenarios[0].map_path, stop,
                                  png_dir, logs, record_dir) as stack:
                    while not stop.is_set():
                        try:
                            index = todo.get_nowait()
                        except queue.Empty:
                            return
                        record = stack.evaluate(scenarios[index], index, bar)
                        on_record(index, record)
                        bar.finished(record)
                        index = None
            except Interrupted:
                return
            except StackFailed as error:
                if index is not None and not stop.is_set():
                    todo.put(index)  # another stack runs it
                words = "" if stack is None or stack.keep_logs else "\n" + stack.last_words()
                with lock:
                    failures.append(f"stack {number} failed: {error}{words}")

    threads = [threading.Thread(target=work, args=(number,), name=f"eval-worker-{number}")
               for number in range(workers)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    if stop.is_set():
        return EXIT_INTERRUPTED
    for failure in failures:
        print(f"\njde-eval: {failure}", file=sys.stderr)
    left = todo.qsize()
    if left:
        print(f"jde-eval: {left} scenario(s) not run", file=sys.stderr)
    return EXIT_STACK if failures or left else EXIT_OK


def check_dask() -> None:
    """ValueError (one line) unless dask.distributed can be imported."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ValueError("--dask needs dask.distributed: pip install 'jde-nav[dask]'") from None


def run_dask(address: str, plan: StackPlan, scenarios: list[Scenario], workers: int,
             on_record: OnRecord, bar: ProgressBar, png_dir: Path | None = None) -> int:
    from services.eval_dask import run  # dask is an optional extra

    with contextlib.suppress(KeyboardInterrupt):
        return run(address, plan, scenarios, workers, on_record, bar, png_dir)
    return EXIT_STACK
