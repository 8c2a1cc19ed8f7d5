"""``jde up`` as a child of a test or benchmark: its output files, the pids it announced
(restarts included), bounded waits on what it prints."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

from harness.processes import REPO, free_port, poll


class Up:
    """A ``jde up`` child of the test, its output files and the pids it announced."""

    def __init__(self, tmp_path: Path, robot: str, *args: str, map_name: str = "small",
                 rate: float = 5.0, env: dict[str, str] | None = None) -> None:
        self.out = tmp_path / "up.out"
        self.err = tmp_path / "up.err"
        self.router = f"tcp/127.0.0.1:{free_port()}"
        self.robot = robot
        environment = dict(os.environ, PYTHONPATH=str(REPO), **(env or {}))
        with open(self.out, "wb") as out, open(self.err, "wb") as err:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "bringup.up", "up", "--map", map_name, "--rate",
                 str(rate), "--router", self.router, "--robot", robot,
                 "--health-period", "1", *args], cwd=tmp_path, env=environment, stdout=out,
                stderr=err, start_new_session=True)

    def stdout(self) -> str:
        return self.out.read_text(errors="replace")

    def stderr(self) -> str:
        return self.err.read_text(errors="replace")

    def pids(self) -> dict[str, int]:
        """The pids announced at start."""
        match = re.search(r"started (.*)", self.stdout())
        return {name: int(pid) for name, pid in re.findall(r"([\w-]+) \(pid (\d+)\)",
                                                            match.group(1))} if match else {}

    def current_pids(self) -> dict[str, int]:
        """The latest pid of every process (after restarts)."""
        pids = self.pids()
        for name, pid in re.findall(r"restarted ([\w-]+) \(pid (\d+)", self.stdout()):
            pids[name] = int(pid)
        return pids

    def zygote_pids(self) -> list[int]:
        """Every zygote it announced, oldest first."""
        return [int(pid) for pid in re.findall(r"zygote ready \(pid (\d+)", self.stdout())]

    def restart_count(self) -> int:
        """Restarts of its processes announced so far (the zygote's own not counted)."""
        return len(re.findall(r"restarted [\w-]+ \(pid \d+", self.stdout()))

    def wait_zygote(self, count: int, timeout: float = 120.0) -> int:
        """The pid of the ``count``-th zygote it announced (1: the first)."""
        found = poll(lambda: len(self.zygote_pids()) >= count, timeout, f"zygote {count}", 0.1)
        assert found
        return self.zygote_pids()[count - 1]

    def wait_ready(self, timeout: float = 90.0) -> dict[str, int]:
        poll(lambda: "stack ready" in self.stdout() or self.process.poll() is not None,
             timeout, "jde up ready", 0.2)
        if self.process.poll() is not None:
            raise RuntimeError(f"jde up ended: {self.stderr()[-2000:]}")
        return self.pids()

    def wait_restart(self, name: str, count: int, timeout: float = 30.0) -> int:
        """The pid of ``name`` after its ``count``-th restart."""
        pattern = rf"restarted {re.escape(name)} \(pid (\d+), restart {count}\)"
        found = poll(lambda: re.search(pattern, self.stdout()), timeout,
                     f"restart {count} of {name}", 0.1)
        return int(found.group(1))

    def interrupt(self, timeout: float = 20.0) -> int:
        self.process.send_signal(signal.SIGINT)
        return self.process.wait(timeout)

    def kill_everything(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(5)
        for pid in [*self.current_pids().values(), *self.zygote_pids()]:
            if alive(pid):
                os.kill(pid, signal.SIGKILL)


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie is gone for our purpose (nothing runs); read its state.
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


