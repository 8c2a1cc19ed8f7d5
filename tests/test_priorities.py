"""The CPU policy of a running stack, read from the processes themselves (``/proc``), not
from the parameter files: the planning and perception schemas yield to the motor path in
every thread, and only the drivers in control (with the runtime and the simulator) take a
real-time priority."""

from __future__ import annotations

import os
import time

import pytest

from harness.up_process import Up, alive
from schemas import SCHEMAS
from tests.proc_threads import NICE, POLICY, realtime_granted, thread_stats

pytestmark = pytest.mark.slow

# Give-Way and the tracker it reads are on the motor path too: a walker seen late under load
# is a walker hit (CI found it at nice 5 and 10).
MOTOR_PATH = {"runtime", "sim", "vff", "follow-gradient", "give-way", "obstacles"}
DRIVERS = {"vff", "follow-gradient", "give-way", "recovery"}


# Zenoh's shared-memory watchdog threads ("Watchdog Confirmator", "Watchdog Validator")
# raise themselves to a real-time priority in every process that opens a session: Zenoh's
# own choice, periodic and light, not the stack's policy.
ZENOH_OWN = "Watchdog "


def threads(pid: int) -> list[tuple[int, int]]:
    """(niceness, policy) of every thread of ``pid`` but Zenoh's watchdogs."""
    return [(int(fields[NICE]), int(fields[POLICY])) for fields in thread_stats(pid, ZENOH_OWN)]


def test_a_driving_stack_keeps_its_cpu_policy(tmp_path, robot):
    base = os.nice(0)
    stack = Up(tmp_path, robot, "--goal", "8", "4", "--once", rate=1.0)
    try:
        pids = stack.wait_ready()
        assert set(pids) == {"runtime", "sim", *SCHEMAS}
        niceness = {name: {n for n, _ in threads(pid)} for name, pid in pids.items()}
        for name in MOTOR_PATH:
            assert niceness[name] == {base}, (name, niceness[name])
        for name in set(SCHEMAS) - MOTOR_PATH:  # Navigation, Build-Gradient, Recovery
            assert len(niceness[name]) == 1 and min(niceness[name]) > base, (
                name, niceness[name])
        # Who runs at SCHED_FIFO, sampled while the robot drives to the goal.
        realtime: set[str] = set()
        deadline = time.monotonic() + 120.0
        while stack.process.poll() is None and time.monotonic() < deadline:
            for name, pid in pids.items():
                if alive(pid) and any(policy == 1 for _, policy in threads(pid)):
                    realtime.add(name)
            time.sleep(0.02)
        assert stack.process.wait(10) == 0, stack.stderr()[-2000:]
        assert "arrived" in stack.stdout()
    finally:
        stack.kill_everything()
    if realtime_granted():
        # The driver in control took it (Follow-Gradient drives most of that route), and
        # nobody off the motor path ever did.
        assert "follow-gradient" in realtime and "runtime" in realtime, realtime
        assert realtime <= {"runtime", "sim"} | DRIVERS, realtime
    else:
        assert realtime == set()
