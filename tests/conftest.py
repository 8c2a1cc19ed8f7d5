"""Shared fixtures: one Zenoh router per test session on a free loopback port, and helpers
to start project processes against it and stop them all afterwards."""

from __future__ import annotations

import itertools
import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import zenoh

from harness.observer import Observer
from harness.processes import REPO, Processes, free_port, poll, stop_processes
from jde_runtime.transport.zenoh_session import ZenohSettings, make_config

__all__ = ["DOOR", "REPO", "Processes", "free_port", "scenario_file", "stop_processes",
           "wait_until"]
_robot_names = itertools.count(1)

Scenario = tuple[str, str, list[float], list[float], float]
"""One scenario of a jde-eval file: name, map, start [x, y, theta], goal [x, y], timeout_s."""
DOOR: Scenario = ("door", "small", [1.5, 1.5, 0.0], [8.5, 6.5], 60)
"""Through the small map's door: a short run that every stack test can afford."""


def scenario_file(*scenarios: Scenario) -> str:
    """The text of a jde-eval scenario file (robot radius 0.25 m) holding ``scenarios``, one
    key a line, so that tests can edit it as text."""
    lines = ["robot: {radius: 0.25}", "scenarios:"]
    for name, map_name, start, goal, timeout_s in scenarios:
        lines += [f"  - name: {name}", f"    map: {map_name}", f"    start: {start}",
                  f"    goal: {goal}", f"    timeout_s: {timeout_s}"]
    return "\n".join(lines) + "\n"


def wait_until(predicate: Callable[[], object], timeout: float, interval: float = 0.01,
               what: str = "condition") -> object:
    """Poll ``predicate`` until it returns a truthy value; fail the test after ``timeout``."""
    try:
        return poll(predicate, timeout, what, interval)
    except TimeoutError as error:
        pytest.fail(str(error))


@pytest.fixture(scope="session")
def router_endpoint() -> Iterator[str]:
    """A Zenoh router hosted by the test process itself."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(make_config(ZenohSettings(router=endpoint), host_router=True))
    try:
        yield endpoint
    finally:
        router.close()


@pytest.fixture
def robot() -> str:
    """A robot name of its own for each test, so tests never hear each other."""
    return f"t{os.getpid()}x{next(_robot_names)}"


@pytest.fixture
def client(router_endpoint: str) -> Iterator[zenoh.Session]:
    session = zenoh.open(make_config(ZenohSettings(router=router_endpoint)))
    try:
        yield session
    finally:
        session.close()


@pytest.fixture
def observer(client: zenoh.Session, robot: str) -> Iterator[Observer]:
    """Records the robot's state changes and motor commands; acts as the operator."""
    watcher = Observer(client, robot)
    try:
        yield watcher
    finally:
        watcher.close()


def show_logs_if_failed(request: pytest.FixtureRequest, logs: Callable[[], str]) -> None:
    """After a failed test, print what its processes wrote (``logs()``) to stderr."""
    report = getattr(request.node, "rep_call", None)
    if report is not None and report.failed:
        sys.stderr.write(logs())


@pytest.fixture
def processes(router_endpoint: str, robot: str, tmp_path: Path,
              request: pytest.FixtureRequest) -> Iterator[Processes]:
    procs = Processes(router_endpoint, robot, tmp_path)
    try:
        yield procs
    finally:
        procs.stop_all()
        show_logs_if_failed(request, lambda: "".join(
            f"\n----- {label} log -----\n{procs.log(label)[-4000:]}\n"
            for label, _ in procs.started))


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]):
    report = yield
    setattr(item, f"rep_{report.when}", report)
    return report
