"""``jde``: the user command. ``jde up`` (the stack, :mod:`bringup.up`) and the commands that
live in their own modules (``view``, ``record``, ``replay``, ``secrets``, ``ros2``); each answers
``--help``."""

from __future__ import annotations

import sys

from bringup import up
from operator_tools.command_line import commands_usage, run_command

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
    return commands_usage("jde", COMMANDS,
                          "  up       start the whole stack locally (runtime, simulator, schemas)")


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    code = run_command(COMMANDS, argv)
    if code is not None:
        return code
    if not argv or argv[0] in ("-h", "--help"):
        print(usage(), file=sys.stdout if argv else sys.stderr)
        return 0 if argv else 2
    return up.main(argv)


if __name__ == "__main__":
    sys.exit(main())
