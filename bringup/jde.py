"""``jde``: the user command. ``jde up`` (the stack, :mod:`bringup.up`) and the commands that
live in their own modules (``view``, ``record``, ``replay``, ``secrets``, ``ros2``); each answers
``--help``."""

from __future__ import annotations

import importlib
import sys

from bringup import up

COMMANDS = {
    "view": ("viewer.web", "live web page of the robot (and Foxglove with --foxglove)"),
    "record": ("viewer.record", "record every message of a robot to an MCAP file"),
    "replay": ("viewer.replay", "republish a recording over Zenoh on sim time"),
    "secrets": ("bringup.secrets", "create the credentials of every role (secure stack)"),
    "ros2": ("ros2_bridge.cli", "ROS 2: drive a ROS 2 robot (robot), show the stack (expose)"),
}
"""Subcommand → (module with ``main(argv) -> int``, one-line help). Everything else goes to
``jde up``'s parser."""


def usage() -> str:
    lines = ["usage: jde COMMAND [options]  (jde COMMAND --help for each)", "", "commands:",
             "  up       start the whole stack locally (runtime, simulator, schemas)"]
    lines += [f"  {name:<8} {text}" for name, (_, text) in COMMANDS.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in COMMANDS:
        module = importlib.import_module(COMMANDS[argv[0]][0])
        return module.main(argv[1:])
    if not argv or argv[0] in ("-h", "--help"):
        print(usage(), file=sys.stdout if argv else sys.stderr)
        return 0 if argv else 2
    return up.main(argv)


if __name__ == "__main__":
    sys.exit(main())
