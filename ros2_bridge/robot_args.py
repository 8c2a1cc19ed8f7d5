"""The command line and the parameters of ``jde ros2 robot``: the node's parameters with their
defaults, the flags that set them, and the split of ROS's own arguments (``--ros-args``)."""

from __future__ import annotations

import argparse
from typing import Any

from jde_runtime.config.params import add_params_arguments
from jde_runtime.transport.zenoh_session import add_zenoh_arguments
from operator_tools.command_line import OneLineParser, finite

PARAMETERS: dict[str, Any] = {
    "scan_topic": "/scan", "odom_topic": "/odom", "cmd_vel_topic": "/cmd_vel",
    "map_topic": "/map", "pose_topic": "",  # "" = the odometry is the pose on the map
    "stamped": False,  # TwistStamped on cmd_vel (Nav2's enable_stamped_cmd_vel)
    "base_frame": "base_link",  # frame_id of a TwistStamped
    "command_lease_s": 0.3,  # s: no motor command this long → a zero Twist
    "input_timeout_s": 0.5,  # s: no laser or odometry this long → held still
    "max_command_age_s": 0.5,  # s ROS time since the data a command was computed from
    "laser_x": 0.0, "laser_y": 0.0, "laser_yaw": 0.0,  # m, m, rad: base_link → laser
    "clock_hz": 50.0,  # Hz: the stack's Clock
    # SCHED_FIFO priority of every thread (0 = the normal policy): the bridge is the robot on
    # the motor path, as the simulator at --rate 1 (simulator/params.yaml); refused without
    # CAP_SYS_NICE or an rtprio limit, it says so once and runs at the normal priority.
    "realtime_priority": 10,
}


TOPIC_FLAGS = (  # flag, the parameter it sets, its help
    ("--scan", "scan_topic", "sensor_msgs/LaserScan topic"),
    ("--odom", "odom_topic", "nav_msgs/Odometry topic"),
    ("--cmd-vel", "cmd_vel_topic", "topic of the commands (geometry_msgs/Twist)"),
    ("--map-topic", "map_topic", "nav_msgs/OccupancyGrid topic"),
    ("--pose-topic", "pose_topic", "topic of a localiser's geometry_msgs/"
                                   "PoseWithCovarianceStamped (e.g. AMCL's /amcl_pose): the pose "
                                   "on the map, odometry in between"),
)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="jde ros2 robot",
        description="Drive a ROS 2 robot with the stack: sensor_msgs/LaserScan on --scan and "
                    "nav_msgs/Odometry on --odom become the stack's laser and pose, the map "
                    "comes from nav_msgs/OccupancyGrid on --map-topic (or --map FILE), the "
                    "ROS clock is the stack's clock, and the runtime's motor command goes out "
                    "as geometry_msgs/Twist on --cmd-vel. The robot is held still (a zero "
                    "Twist) when commands stop for the lease, when the runtime stops, when "
                    "the laser or odometry go silent, and when this bridge stops. Arguments "
                    "after --ros-args go to ROS (e.g. -p use_sim_time:=true).",
        epilog="example: jde ros2 robot --map office --scan /base_scan --stamped")
    for flag, parameter, what in TOPIC_FLAGS:
        default = PARAMETERS[parameter] or "none: the odometry is the pose on the map"
        parser.add_argument(flag, metavar="TOPIC", dest=parameter,
                            help=f"{what} (default {default})")
    parser.add_argument("--stamped", action="store_true", default=None,
                        help="publish TwistStamped (Nav2's enable_stamped_cmd_vel)")
    parser.add_argument("--map", metavar="FILE",
                        help="serve this map (shipped name or map_server YAML) instead of the "
                             "map topic's")
    parser.add_argument("--laser-offset", nargs=3, type=finite, metavar=("X", "Y", "YAW"),
                        help="the laser's mounting on base_link, m m rad (default 0 0 0); "
                             "with tf2_msgs installed, /tf_static's transform from base_link "
                             "to the scan's frame_id wins where there is one")
    parser.add_argument("--lease", type=finite, metavar="S",
                        help=f"command lease, s (default {PARAMETERS['command_lease_s']:g})")
    parser.add_argument("--input-timeout", type=finite, metavar="S",
                        help="laser/odometry silence that holds the robot, s (default "
                             f"{PARAMETERS['input_timeout_s']:g})")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    add_zenoh_arguments(parser)
    add_params_arguments(parser)
    return parser


def overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The node parameters the command-line flags set (flags win over --ros-args)."""
    given = {parameter: getattr(args, parameter) for _, parameter, _ in TOPIC_FLAGS}
    given.update(stamped=args.stamped, command_lease_s=args.lease,
                 input_timeout_s=args.input_timeout)
    if args.laser_offset:
        given.update(zip(("laser_x", "laser_y", "laser_yaw"), args.laser_offset, strict=True))
    return {key: value for key, value in given.items() if value is not None}


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """(ours, ROS's): everything from ``--ros-args`` on belongs to rclpy."""
    if "--ros-args" in argv:
        at = argv.index("--ros-args")
        return argv[:at], argv[at:]
    return argv, []
