"""No single point of failure in ``jde up``: the zygote's death costs no process, every process
is found (and signalled) by the name of the command that would start it alone, and nothing
outlives a SIGKILLed ``jde up``."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from bringup.composition import SCHEMAS
from harness.stack import StackClient
from harness.up_process import Up, alive
from jde_runtime.transport.zenoh_session import ZenohSettings, make_config
from tests.conftest import wait_until

START = (2.0, 12.25, 0.0)  # west end of the office's main corridor
GOAL = (26.0, 12.25)  # 24 m east along it


def pattern(name: str, robot: str) -> str:
    """What a user types to ``pgrep -f`` / ``pkill -f`` for process ``name`` of a robot."""
    command = {"runtime": "jde-runtime", "sim": "jde-sim"}.get(name, f"jde-schema {name}")
    return f"^{command} .*--robot {robot}( |$)"


def pgrep(regex: str) -> set[int]:
    found = subprocess.run(["pgrep", "-f", "--", regex], capture_output=True, text=True, timeout=10)
    return {int(pid) for pid in found.stdout.split()}


def cmdline(pid: int) -> str:
    return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode().strip()


@pytest.fixture
def up(tmp_path: Path, robot: str) -> Iterator[Up]:
    stack = Up(tmp_path, robot)
    try:
        yield stack
    finally:
        stack.kill_everything()


def test_every_process_is_found_by_its_name_and_none_outlives_a_killed_jde_up(up, robot):
    pids = up.wait_ready()
    assert set(pids) == {"runtime", "sim", *SCHEMAS} and len(pids) == 9
    [zygote] = up.zygote_pids()
    for name, pid in pids.items():
        assert pgrep(pattern(name, robot)) == {pid}, (name, cmdline(pid))
        assert f"--router {up.router} --robot {robot}" in cmdline(pid)
    assert cmdline(pids["vff"]).startswith("jde-schema vff --clock sim --router ")
    assert "supervisor.zygote" not in " ".join(cmdline(pid) for pid in pids.values())
    assert pgrep(rf"^jde-zygote \(fork server of pid {up.process.pid}\)$") == {zygote}
    assert pgrep(pattern("vff", robot + "-other")) == set()  # another robot's: not ours

    # Signalled by name: only that process dies, and it is restarted.
    subprocess.run(["pkill", "-KILL", "-f", "--", pattern("vff", robot)], check=True, timeout=10)
    new_vff = up.wait_restart("vff", 1)
    assert pgrep(pattern("vff", robot)) == {new_vff} and new_vff != pids["vff"]
    assert all(alive(pid) for name, pid in pids.items() if name != "vff")
    assert up.restart_count() == 1

    # SIGKILL of jde up itself: every child follows it (their parent-death signal).
    everything = [*{**pids, "vff": new_vff}.values(), zygote]
    assert all(alive(pid) for pid in everything)  # positive control
    up.process.kill()
    up.process.wait(5)
    # Each child is sent SIGTERM and shuts down on its own; on a loaded machine the runtime's
    # shutdown has taken more than 5 s, so the bound is 20 s (a leaked process never ends).
    deadline = time.monotonic() + 20.0
    while any(alive(pid) for pid in everything) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = [cmdline(pid) for pid in everything if alive(pid)]
    assert left == [], left
    assert pgrep(f"--robot {robot}( |$)") == set()


@pytest.mark.slow
def test_a_killed_zygote_costs_no_process_and_the_goal_arrives(tmp_path, robot):
    stack = Up(tmp_path, robot, map_name="office", rate=1.0)
    try:
        pids = stack.wait_ready()
        [zygote] = stack.zygote_pids()
        with zenoh.open(make_config(ZenohSettings(router=stack.router))) as session, \
                StackClient(session, robot) as client:
            client.wait_ready()
            client.reset(START)
            goal_id = client.send_goal(*GOAL)
            wait_until(lambda: (pose := client.last_pose()) is not None
                       and pose.x > START[0] + 3.0, 60, interval=0.1,
                       what="the robot 3 m on its way")
            os.kill(zygote, signal.SIGKILL)
            new_zygote = stack.wait_zygote(2, timeout=120.0)
            status = client.wait_outcome(goal_id, 120.0)
            assert status.phase == "arrived", status
            assert client.collisions == []
        # No process died with the zygote: the same nine pids, none restarted.
        assert all(alive(pid) for pid in pids.values())
        assert stack.current_pids() == pids and stack.restart_count() == 0
        assert re.search(rf"the zygote \(pid {zygote}\) ended .*every child runs on",
                         stack.stdout())
        assert not alive(zygote) and alive(new_zygote)
        # Positive control: a child killed now is noticed, and forked by the new zygote.
        os.kill(pids["vff"], signal.SIGKILL)
        new_vff = stack.wait_restart("vff", 1)
        assert alive(new_vff) and "spawning it" not in stack.stdout()
        assert stack.restart_count() == 1
    finally:
        stack.kill_everything()
