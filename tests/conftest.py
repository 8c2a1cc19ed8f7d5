"""Shared fixtures: one Zenoh router per test session on a free loopback port, and helpers
to start project processes against it and stop them all afterwards."""

from __future__ import annotations

import itertools
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import zenoh

from jde_runtime.zenoh_session import ZenohSettings, make_config
from tests.observer import Observer

REPO = Path(__file__).resolve().parents[1]
_robot_names = itertools.count(1)


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def wait_until(predicate: Callable[[], object], timeout: float, interval: float = 0.01,
               what: str = "condition") -> object:
    """Poll ``predicate`` until it returns a truthy value; fail the test after ``timeout``."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout:.1f} s waiting for {what}")
        time.sleep(interval)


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


def stop_processes(started: list[subprocess.Popen[bytes]], grace_s: float = 5.0) -> None:
    """SIGTERM every process still running (newest first), then SIGKILL those still there
    after ``grace_s``: nothing a test started outlives it."""
    for process in reversed(started):
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for process in started:
        try:
            process.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(5)


class Processes:
    """Starts ``python -m module ...`` children and guarantees they are all gone at the end."""

    def __init__(self, endpoint: str, robot: str, log_dir: Path) -> None:
        self.endpoint, self.robot, self.log_dir = endpoint, robot, log_dir
        self.started: list[tuple[str, subprocess.Popen[bytes]]] = []

    def start(self, label: str, module: str, *args: str,
              env: dict[str, str] | None = None) -> subprocess.Popen[bytes]:
        environment = dict(os.environ, JDE_ROUTER=self.endpoint, JDE_ROBOT=self.robot,
                           PYTHONPATH=str(REPO), PYTHONUNBUFFERED="1")
        environment.update(env or {})
        log = open(self.log_dir / f"{label}.log", "ab")  # noqa: SIM115 - closed with the process
        process = subprocess.Popen([sys.executable, "-m", module, *args], cwd=REPO,
                                   env=environment, stdout=log, stderr=subprocess.STDOUT)
        log.close()
        self.started.append((label, process))
        return process

    def log(self, label: str) -> str:
        path = self.log_dir / f"{label}.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def stop(self, process: subprocess.Popen[bytes], timeout: float = 5.0) -> int:
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
            try:
                process.wait(timeout)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(5)
        return process.returncode

    def stop_all(self) -> None:
        stop_processes([process for _, process in self.started])


@pytest.fixture
def processes(router_endpoint: str, robot: str, tmp_path: Path,
              request: pytest.FixtureRequest) -> Iterator[Processes]:
    procs = Processes(router_endpoint, robot, tmp_path)
    try:
        yield procs
    finally:
        procs.stop_all()
        failed = getattr(request.node, "rep_call", None)
        if failed is not None and failed.failed:
            for label, _ in procs.started:
                sys.stderr.write(f"\n----- {label} log -----\n{procs.log(label)[-4000:]}\n")


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]):
    report = yield
    setattr(item, f"rep_{report.when}", report)
    return report
