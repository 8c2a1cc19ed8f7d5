"""The lifetime of a bridge process, the same for ``jde ros2 robot`` and ``jde ros2 expose``:
rclpy started without its own signal handlers (ours stop the robot first), one node, one Zenoh
session, the bridge run until ``stop``, and everything closed again in the reverse order."""

from __future__ import annotations

import contextlib
import sys
import threading
from collections.abc import Callable, Sequence
from types import SimpleNamespace
from typing import Any, Protocol

import zenoh

from jde_runtime.transport.zenoh_session import ZenohSettings, open_session


class Bridge(Protocol):
    def run(self, stop: threading.Event) -> None: ...


def run_node(ros: SimpleNamespace, program: str, node_name: str, ros_args: Sequence[str],
             settings: ZenohSettings, stop: threading.Event,
             bridge: Callable[[Any, zenoh.Session], Bridge],
             parameters: Sequence[Any] = ()) -> int:
    """Run ``bridge(node, session)`` until ``stop``; the exit status (1: no router)."""
    ros.rclpy.init(args=[program.replace(" ", "_"), *ros_args],
                   signal_handler_options=ros.signals.SignalHandlerOptions.NO)
    node = None
    try:
        node = ros.node.Node(node_name, parameter_overrides=list(parameters))
        try:
            session = open_session(settings, stop=stop)
        except ConnectionError as error:
            if stop.is_set():
                return 0
            print(f"{program}: error: {error}", file=sys.stderr)
            return 1
        try:
            bridge(node, session).run(stop)
        finally:
            session.close()
    finally:
        if node is not None:
            node.destroy_node()
        with contextlib.suppress(Exception):  # already shut down by a signal elsewhere
            ros.rclpy.shutdown()
    return 0
