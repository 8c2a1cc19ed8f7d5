"""A process's threads as the kernel shows them (``/proc/PID/task/*/stat``), and whether a
process started here may take a real-time priority: what the CPU-policy tests read."""

from __future__ import annotations

import contextlib
import subprocess
import sys
from pathlib import Path

# Indices into a task's stat after its ")": field N of proc(5) is index N - 3.
NICE = 16  # field 19
RT_PRIORITY = 37  # field 40
POLICY = 38  # field 41 (0 = SCHED_OTHER, 1 = SCHED_FIFO)


def thread_stats(pid: int, skip: str | None = None) -> list[list[str]]:
    """The stat fields of every thread of ``pid`` still there, but those whose name starts
    with ``skip`` (none once the process itself is gone)."""
    stats = []
    try:
        tasks = list(Path(f"/proc/{pid}/task").iterdir())
    except OSError:  # the process ended since it was last seen alive
        return stats
    for task in tasks:
        with contextlib.suppress(OSError):
            if skip is not None and (task / "comm").read_text().startswith(skip):
                continue
            stats.append((task / "stat").read_text().rsplit(")", 1)[1].split())
    return stats


def realtime_granted() -> bool:
    """Whether a process started here may take a real-time priority (CAP_SYS_NICE)."""
    probe = subprocess.run([sys.executable, "-c", "import os; os.sched_setscheduler("
                            "0, os.SCHED_FIFO, os.sched_param(1))"], capture_output=True)
    return probe.returncode == 0
