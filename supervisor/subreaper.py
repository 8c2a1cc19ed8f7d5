"""The supervisor as the children's subreaper, and a child it reaps without having forked it.

The zygote's children are forked by an intermediate that exits at once (supervisor/zygote.py),
so the kernel re-parents them to the nearest ancestor marked a child subreaper: the
supervisor, which must then reap them itself. Nothing else in the supervisor waits for them
(``subprocess`` waits only for its own pids), so a child's pid stays its own until
:class:`AdoptedProcess` reaps it: signalling it by pid (or process group) before that never
reaches another process.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import select
import signal
import subprocess
import threading
import time
from typing import IO

PR_SET_CHILD_SUBREAPER = 36
ADOPTION_TIMEOUT_S = 5.0  # s wall: the intermediate exits right after forking the child


def become_subreaper() -> bool:
    """Mark this process a child subreaper (Linux ≥ 3.4); False where it cannot be."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


class AdoptedProcess:
    """A child the zygote forked and the supervisor adopted, with the part of
    :class:`subprocess.Popen` the supervisor uses (``pid``, ``stdout``, ``returncode``,
    ``poll``, ``wait``, ``send_signal``, ``kill``); signals go to its whole process group.
    A thread waits for its end on a pidfd and reaps it."""

    def __init__(self, pid: int, exited: threading.Event) -> None:
        self.pid = pid
        self.stdout: IO[bytes] | None = None
        self.returncode: int | None = None
        self._pidfd = os.pidfd_open(pid)  # the pid is ours until we reap it: no race
        self._exited = exited
        self._ended = threading.Event()
        self._lock = threading.Lock()  # no signal by pid once it is reaped
        threading.Thread(target=self._reap, name=f"reap-{pid}", daemon=True).start()

    def poll(self) -> int | None:
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        if not self._ended.wait(timeout):
            raise subprocess.TimeoutExpired(f"pid {self.pid}", timeout or 0.0)
        assert self.returncode is not None
        return self.returncode

    def send_signal(self, signum: int) -> None:
        with self._lock:
            if self.returncode is not None:
                return
            try:
                os.killpg(self.pid, signum)
            except (ProcessLookupError, PermissionError):
                with contextlib.suppress(ProcessLookupError):
                    os.kill(self.pid, signum)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)

    def _reap(self) -> None:
        select.select([self._pidfd], [], [])  # readable once it has ended
        deadline = time.monotonic() + ADOPTION_TIMEOUT_S
        while True:
            with self._lock:
                try:
                    _, status = os.waitpid(self.pid, 0)
                    self.returncode = os.waitstatus_to_exitcode(status)
                except ChildProcessError:
                    # Ended while the intermediate was still its parent: ours in a moment.
                    if time.monotonic() > deadline:  # someone else's, never ours
                        self.returncode = -signal.SIGKILL
                if self.returncode is not None:
                    os.close(self._pidfd)
                    break
            time.sleep(0.005)
        self._ended.set()
        self._exited.set()
