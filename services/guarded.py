"""``python -m services.guarded PARENT_PID MODULE ARGS...``: run MODULE as ``__main__`` in a
child that dies with its supervisor (Linux parent-death signal), set from inside the child so
the supervisor needs no pre-exec hook (unsafe in a process with threads: a supervisor that
restarts children has them)."""

from __future__ import annotations

import contextlib
import ctypes
import os
import runpy
import signal
import sys

PR_SET_PDEATHSIG = 1


def die_with(parent: int) -> bool:
    """Arm SIGTERM for when our parent dies; False if ``parent`` is already gone (we were
    re-parented before the signal was armed)."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    return os.getppid() == parent


def main() -> None:
    parent, module, *args = sys.argv[1:]
    if not die_with(int(parent)):
        sys.exit(1)
    sys.argv = [module, *args]
    runpy.run_module(module, run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main()
