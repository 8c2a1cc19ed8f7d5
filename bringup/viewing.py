"""The viewer's part of ``jde up`` (``--view``, ``--foxglove``, ``--record``) and of
``jde-eval`` (``--record-dir``). The viewer (:mod:`viewer`) is a user program above this
layer: it is started as a child process by module name, never imported from here."""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import zenoh

from jde_runtime.security.credentials import credentials_file
from jde_runtime.transport.zenoh_session import ZenohSettings
from jde_runtime.wire.keys import Keys
from operator_tools import client
from operator_tools.command_line import VIEW_PORT, add_foxglove_arguments, port_number
from supervisor.supervision import REPO, ProcessSpec, stop_processes

VIEW_MODULE, RECORD_MODULE = "viewer.web", "viewer.record"
RECORDER_READY_S = 60.0  # s wall: a recorder's session is up (it printed so) within this
TRACE_WAIT_S = 15.0  # s wall: a scenario's trace is waited for before its recording closes
STOP_WAIT_S = 20.0  # s wall: a recorder closes its file after SIGTERM within this


def add_up_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--view", action="store_true",
                        help="also serve the live web page (jde view) and print its URL")
    parser.add_argument("--view-port", type=port_number, default=VIEW_PORT, metavar="PORT",
                        help="with --view: the page's port (default %(default)s)")
    add_foxglove_arguments(parser, when="with --view: ")
    parser.add_argument("--record", metavar="RUN.mcap", type=Path,
                        help="record the whole run to RUN.mcap (jde record)")


def validate_up(args: argparse.Namespace) -> None:
    """ValueError (one line) for viewer options that cannot work."""
    if args.foxglove and not args.view:
        raise ValueError("--foxglove needs --view")
    if args.record is not None:
        if args.record.exists():
            raise ValueError(f"{args.record} exists: record to another file")
        if not args.record.parent.resolve().is_dir():
            raise ValueError(f"no directory {args.record.parent} for {args.record.name}")


def extra_specs(args: argparse.Namespace) -> list[ProcessSpec]:
    """The viewer and recorder children ``jde up`` starts after the stack's."""
    common = ("--router", args.router, "--robot", args.robot)
    params = ("--params", args.params) if args.params else ()
    specs = []
    if args.view:
        view = common + params + ("--port", str(args.view_port))
        if args.foxglove:
            view += ("--foxglove", "--foxglove-port", str(args.foxglove_port))
        specs.append(ProcessSpec("view", VIEW_MODULE, view))
    if args.record is not None:
        # --numbered: a recorder restarted by the supervisor keeps its predecessor's file.
        specs.append(ProcessSpec("record", RECORD_MODULE,
                                 common + params + ("--out", str(args.record), "--numbered")))
    return specs


def announce(args: argparse.Namespace) -> list[str]:
    """Lines ``jde up`` prints about them when it starts."""
    lines = []
    if args.view:
        lines.append(f"live view: http://127.0.0.1:{args.view_port}/ (open it in a browser; "
                     "click the map to send a goal)")
        if args.foxglove:
            lines.append(f"Foxglove: open connection ws://127.0.0.1:{args.foxglove_port}")
    if args.record is not None:
        lines.append(f"recording to {args.record}")
    return lines


@contextlib.contextmanager
def record_run(settings: ZenohSettings, directory: Path | None, name: str,
               goal_id: Callable[[], int | None]) -> Iterator[None]:
    """Record what happens inside the ``with`` block to ``directory/name.mcap`` with a
    ``jde record`` child (nothing when ``directory`` is None). Before the file is closed,
    Navigation's trace of the goal ``goal_id()`` is waited for, so the file holds it."""
    if directory is None:
        yield
        return
    env = {key: value for key, value in os.environ.items() if key not in PASSWORD_ENV}
    env.update(PYTHONPATH=os.pathsep.join(
        filter(None, [str(REPO), os.environ.get("PYTHONPATH", "")])), PYTHONUNBUFFERED="1")
    with contextlib.ExitStack() as files:
        if settings.user and settings.password:  # a secure stack: it logs in as we do, by a
            env.update(files.enter_context(  # 0600 file (jde_runtime/security/credentials.py)
                credentials_file(settings.user, settings.password)))
        with _recorder(env, settings, directory, name, goal_id):
            yield


PASSWORD_ENV = ("JDE_ZENOH_USER", "JDE_ZENOH_PASSWORD")


@contextlib.contextmanager
def _recorder(env: dict[str, str], settings: ZenohSettings, directory: Path, name: str,
              goal_id: Callable[[], int | None]) -> Iterator[None]:
    process = subprocess.Popen(
        [sys.executable, "-m", RECORD_MODULE, "--out", str(directory / f"{name}.mcap"),
         "--force", "--router", settings.router, "--robot", settings.robot],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env)
    lines: list[str] = []
    ready = threading.Event()

    def read() -> None:
        assert process.stdout is not None
        for raw in process.stdout:
            lines.append(raw.decode(errors="replace").rstrip())
            if "recording robot" in lines[-1]:
                ready.set()

    reader = threading.Thread(target=read, name=f"record-{name}", daemon=True)
    reader.start()
    try:
        if not ready.wait(RECORDER_READY_S):
            raise RuntimeError(f"jde record did not start: {' | '.join(lines[-5:])}")
        yield
        goal = goal_id()
        if goal is not None:
            _wait_trace(settings, goal)
    finally:
        stop_processes([process], STOP_WAIT_S)
        reader.join(timeout=2.0)


def _wait_trace(settings: ZenohSettings, goal: int) -> None:
    """Until Navigation serves the trace of ``goal`` (bounded: the recording closes anyway)."""
    keys = Keys(settings.robot)
    deadline = time.monotonic() + TRACE_WAIT_S
    with client.connect(settings) as session:
        while time.monotonic() < deadline:
            with contextlib.suppress(zenoh.ZError):
                trace = client.last_trace(session, keys, timeout=2.0)
                if trace is not None and trace.goal_id == goal:
                    time.sleep(1.0)  # the recorder polls it too: give it a turn
                    return
            time.sleep(0.3)
