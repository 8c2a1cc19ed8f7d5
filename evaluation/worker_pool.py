"""jde-eval's stacks: one private stack (own router on a free loopback port, own robot name),
and N of them side by side sharing the scenarios (``--workers``). ``--dask`` is
:mod:`evaluation.dask_pool`; both hand each record to ``on_record(index, record)`` as it
arrives, whichever stack ran it.

A scenario's record does not depend on which stack ran it nor on what ran before it there:
each run starts from a paused reset, and in lockstep the schedule is the same whatever the
load of the machine.
"""

from __future__ import annotations

import contextlib
import queue
import sys
import tempfile
import threading
from pathlib import Path

from evaluation.outcome import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_STACK,
    Interrupted,
    ProgressBar,
    StackFailed,
)
from evaluation.private_stack import OnRecord, PrivateStack, StackPlan
from simulator.scenario import Scenario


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
    from evaluation.dask_pool import run  # dask is an optional extra

    with contextlib.suppress(KeyboardInterrupt):
        return run(address, plan, scenarios, workers, on_record, bar, png_dir)
    return EXIT_STACK
