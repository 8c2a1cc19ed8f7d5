"""``python -m supervisor.guarded PARENT_PID NAME TITLE MODULE ARGS...``: run MODULE as ``__main__``
in a child that dies with its supervisor (Linux parent-death signal), set from inside the
child so the supervisor needs no pre-exec hook (unsafe in a process with threads: a
supervisor that restarts children has them), and that shows TITLE in ``ps`` (the command
that would start it alone) and NAME as its short name, rather than this module's command
line."""

from __future__ import annotations

import contextlib
import ctypes
import os
import runpy
import signal
import sys

import setproctitle

PR_SET_PDEATHSIG = 1
PR_SET_NAME = 15


def die_with(parent: int) -> bool:
    """Arm SIGTERM for when our parent dies; False if ``parent`` is already gone (we were
    re-parented before the signal was armed)."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    return os.getppid() == parent


def show_as(title: str, name: str) -> None:
    """What ``ps aux``, ``pgrep -f`` and ``top -c`` show (``title``, for the whole command
    line) and ``ps -o comm``, ``top`` show (``name``, 15 bytes), not "python -m ..."."""
    setproctitle.setproctitle(title)
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_NAME, name.encode()[:15])


def main() -> None:
    parent, name, title, module, *args = sys.argv[1:]
    if not die_with(int(parent)):
        sys.exit(1)
    show_as(title, name)
    sys.argv = [module, *args]
    runpy.run_module(module, run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main()
