"""``jde up``: starts every process, prefixes their output, reports a death loudly and stops
everything on Ctrl-C with nothing left running."""

from __future__ import annotations

import os
import re
import signal
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from bringup import up
from bringup.composition import SCHEMAS
from harness.up_process import Up, alive
from tests.conftest import wait_until

EXPECTED = {"runtime", "sim", *SCHEMAS}  # every registered schema (Navigation's hierarchy)
UP = f"{len(EXPECTED)}/{len(EXPECTED)}"  # the health line with every process up


@pytest.fixture
def jde_up(tmp_path: Path, robot: str) -> Iterator[Callable[..., Up]]:
    started: list[Up] = []

    def start(*args: str) -> Up:
        instance = Up(tmp_path, robot, *args)
        started.append(instance)
        return instance

    yield start
    for instance in started:
        instance.kill_everything()


def test_up_starts_everything_and_ctrl_c_stops_all(jde_up):
    stack = jde_up()
    pids = stack.wait_ready()
    assert set(pids) == EXPECTED
    assert all(alive(pid) for pid in pids.values())
    wait_until(lambda: f"health: {UP} processes up" in stack.stdout(), 15, interval=0.2,
               what="a health line")
    output = stack.stdout()
    for name in EXPECTED:  # every line of a child is prefixed with its name
        assert re.search(rf"^{re.escape(name)}\s+\| .*INFO", output, re.MULTILINE), name
    health = next(line for line in output.splitlines() if "health:" in line)
    assert "navigation SLEPT" in health and "sim t=" in health

    assert stack.interrupt() == 0, stack.stderr()
    assert [name for name, pid in pids.items() if alive(pid)] == []
    assert "still running: nothing" in stack.stdout()
    assert "Traceback" not in stack.stderr()


def test_a_killed_child_is_reported_loudly_and_restarted(jde_up):
    stack = jde_up()
    pids = stack.wait_ready()
    os.kill(pids["vff"], signal.SIGKILL)
    wait_until(lambda: "PROCESS vff" in stack.stderr(), 10, interval=0.2,
               what="the death report")
    report = stack.stderr()
    assert f"!!! PROCESS vff (pid {pids['vff']}) DIED: killed by SIGKILL" in report
    assert "restarting vff in 0.2 s (exit status -9)" in report
    restarted = wait_until(lambda: re.search(r"restarted vff \(pid (\d+), restart 1\)",
                                             stack.stdout()), 15, interval=0.2,
                           what="the restart")
    new_pid = int(restarted.group(1))
    assert new_pid != pids["vff"] and alive(new_pid)
    wait_until(lambda: re.search(UP + r" processes up \| restarts vff 1 \|.*vff SLEPT",
                                 stack.stdout()), 20, interval=0.2,
               what="the health line counting the restart, vff known again")
    assert stack.interrupt() == 0  # a recovered death is not a failure of the stack
    assert [name for name, pid in {**pids, "vff": new_pid}.items() if alive(pid)] == []


def test_bad_arguments_start_nothing(capsys, tmp_path):
    assert up.main(["up", "--map", "no-such-map"]) == 2
    assert up.main(["up", "--scenario", str(tmp_path / "missing.yaml")]) == 2
    assert up.main(["up", "--figure", "x.png"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 3 and all(line.startswith("jde up: error:") for line in lines)
    with pytest.raises(SystemExit) as exit_info:
        up.main(["up", "--rate", "fast"])
    assert exit_info.value.code == 2
