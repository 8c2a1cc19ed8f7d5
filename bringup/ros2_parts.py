"""The ROS 2 part of ``jde up`` (``--ros2 robot``, ``--ros2 expose``, ``--ros2-no-goals``): a
ROS 2 robot in the simulator's place (its bridge is one of the stack's processes:
:mod:`bringup.composition`) and the stack shown to ROS 2 tools. The bridges
(:mod:`ros2_bridge`) are started as child processes by module name, never imported from
here."""

from __future__ import annotations

import argparse

from bringup import secure
from supervisor.supervision import ProcessSpec

PARTS = ("robot", "expose")
EXPOSE_MODULE = "ros2_bridge.expose"


def add_up_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--ros2", action="append", choices=PARTS, default=[],
                        metavar="robot|expose",
                        help="robot: drive a ROS 2 robot (jde ros2 robot: /scan, /odom, /map "
                             "in, /cmd_vel out) in place of the simulator, --map then being "
                             "the map served to the schemas; expose: also show the stack to "
                             "ROS 2 tools (jde ros2 expose); both may be given")
    parser.add_argument("--ros2-no-goals", action="store_true",
                        help="with --ros2 expose: read only, take no goal or cancel from ROS "
                             "(jde ros2 expose --no-goals); under --secrets it then runs with "
                             "the observer role instead of the operator's")


def drives_robot(args: argparse.Namespace) -> bool:
    """Whether a ROS 2 robot takes the simulator's place (``--ros2 robot``)."""
    return "robot" in args.ros2


def validate_up(args: argparse.Namespace) -> None:
    """ValueError (one line) for ROS 2 options that cannot work."""
    if drives_robot(args):
        excluded = [flag for flag, given in (("--no-sim", args.no_sim),
                                             ("--rate", args.rate is not None),
                                             ("--lockstep", args.lockstep),
                                             ("--scenario", args.scenario),
                                             ("--intruder", args.intruder)) if given]
        if excluded:
            raise ValueError(f"--ros2 robot (a ROS 2 robot in place of the simulator) excludes "
                             f"{', '.join(excluded)}")
    if args.ros2_no_goals and "expose" not in args.ros2:
        raise ValueError("--ros2-no-goals needs --ros2 expose")


def extra_specs(args: argparse.Namespace) -> list[ProcessSpec]:
    """The ROS 2 tools' bridge ``jde up`` starts after the stack's processes (--ros2 expose)."""
    if "expose" not in args.ros2:
        return []
    # Beside a ROS 2 robot its driver has /scan, /odom and the TF: the stack's go under /jde.
    beside = (("--ros-args", "-r", "__ns:=/jde", "-p", "publish_tf:=false")
              if drives_robot(args) else ())
    read_only = (secure.READ_ONLY_ARG,) if args.ros2_no_goals else ()
    return [ProcessSpec("ros2-expose", EXPOSE_MODULE,
                        ("--router", args.router, "--robot", args.robot) + read_only + beside)]
