"""``jde ros2 robot|expose``: the ROS 2 commands (each module answers ``--help``)."""

from __future__ import annotations

import sys

from operator_tools.command_line import commands_usage, run_command

COMMANDS = {
    "robot": ("ros2_bridge.robot", "drive a ROS 2 robot (/scan, /odom, /map → stack → /cmd_vel)"),
    "expose": ("ros2_bridge.expose", "show the stack to ROS 2 tools (rviz2): topics and goals"),
}


def usage() -> str:
    return commands_usage("jde ros2", COMMANDS)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    code = run_command(COMMANDS, argv)
    if code is not None:
        return code
    if argv and argv[0] in ("-h", "--help"):
        print(usage())
        return 0
    wrong = f"unknown command {argv[0]!r}; " if argv else ""
    print(f"jde ros2: error: {wrong}expected one of {', '.join(COMMANDS)}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
