"""Project processes started against a router, and guaranteed gone afterwards."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from supervisor.supervision import stop_processes

REPO = Path(__file__).resolve().parents[1]


def free_port() -> int:
    """A TCP port on loopback that nobody listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def poll(predicate: Callable[[], object], timeout: float, what: str, interval: float = 0.02,
         error: type[Exception] = TimeoutError) -> object:
    """Call ``predicate`` every ``interval`` s until it returns a truthy value (returned);
    raise ``error`` after ``timeout`` wall seconds: the bounded wait of every rig."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise error(f"timed out after {timeout:.1f} s waiting for {what}")
        time.sleep(interval)


class Processes:
    """Starts ``python -m module ...`` children with the router endpoint and robot name in
    their environment, logs each to ``log_dir/LABEL.log``; :meth:`stop_all` ends them all."""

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
        stop_processes([process], timeout)
        return process.returncode

    def stop_all(self) -> None:
        stop_processes([process for _, process in self.started])
