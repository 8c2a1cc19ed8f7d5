"""The viewer's part of ``jde up`` (``--view``, ``--foxglove``, ``--record``) and of
``jde-eval`` (``--record-dir``): extra arguments, extra child processes, one recording per
scenario. Kept here so the stack's own modules only call in."""

from __future__ import annotations

import argparse
import contextlib
import threading
from collections.abc import Iterator
from pathlib import Path

from jde_runtime.zenoh_session import ZenohSettings
from services.launch import ProcessSpec
from viewer.web import port_number, url_for

TRACE_WAIT_S = 15.0  # s wall: a scenario's trace is waited for before its recording closes


def add_up_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--view", action="store_true",
                        help="also serve the live web page (jde view) and print its URL")
    parser.add_argument("--view-port", type=port_number, default=8080, metavar="PORT",
                        help="with --view: the page's port (default %(default)s)")
    parser.add_argument("--foxglove", action="store_true",
                        help="with --view: also serve Foxglove on --foxglove-port")
    parser.add_argument("--foxglove-port", type=port_number, default=8765, metavar="PORT",
                        help="Foxglove WebSocket port (default %(default)s)")
    parser.add_argument("--record", metavar="RUN.mcap", type=Path,
                        help="record the whole run to RUN.mcap (jde record)")


def validate_up(args: argparse.Namespace) -> None:
    """ValueError (one line) for viewer options that cannot work."""
    if args.foxglove and not args.view:
        raise ValueError("--foxglove needs --view")
    if args.record is not None:
        from viewer.record import check_output
        check_output(args.record)


def extra_specs(args: argparse.Namespace) -> list[ProcessSpec]:
    """The viewer and recorder children ``jde up`` should start (after the stack's)."""
    common = ("--router", args.router, "--robot", args.robot)
    params = ("--params", args.params) if args.params else ()
    specs = []
    if args.view:
        view = common + params + ("--port", str(args.view_port))
        if args.foxglove:
            view += ("--foxglove", "--foxglove-port", str(args.foxglove_port))
        specs.append(ProcessSpec("view", "viewer.web", view))
    if args.record is not None:
        specs.append(ProcessSpec("record", "viewer.record",
                                 common + params + ("--out", str(args.record))))
    return specs


def announce(args: argparse.Namespace) -> list[str]:
    """Lines ``jde up`` prints about them when it starts."""
    lines = []
    if args.view:
        lines.append(f"live view: {url_for('127.0.0.1', args.view_port)} (open it in a "
                     "browser; click the map to send a goal)")
        if args.foxglove:
            lines.append(f"Foxglove: open connection ws://127.0.0.1:{args.foxglove_port}")
    if args.record is not None:
        lines.append(f"recording to {args.record}")
    return lines


@contextlib.contextmanager
def record_run(settings: ZenohSettings, directory: Path | None, name: str) -> Iterator[None]:
    """Record what happens inside the ``with`` block to ``directory/name.mcap`` (nothing when
    ``directory`` is None); the run's trace is waited for before the file is closed."""
    if directory is None:
        yield
        return
    from viewer.record import Recorder
    recorder = Recorder(settings, directory / f"{name}.mcap", overwrite=True)
    recorder.start()
    poller = threading.Thread(target=recorder.poll, name=f"record-{name}", daemon=True)
    poller.start()
    try:
        yield
        recorder.wait_trace(TRACE_WAIT_S)
    finally:
        recorder.stop_event.set()
        poller.join(timeout=5.0)
        recorder.finish()
