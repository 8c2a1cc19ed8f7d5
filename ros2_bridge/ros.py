"""The one place rclpy is imported, lazily: the rest of jde-nav works without the extra.

:func:`load` returns the ROS modules the nodes use, or raises :class:`MissingROS` whose text
is the one line telling the user what to install. In a sourced ROS 2 environment (Jazzy,
Kilted, any RMW) that environment's rclpy is found first and used as it is.
"""

from __future__ import annotations

import importlib
from types import SimpleNamespace

INSTALL_HINT = ("ROS 2 Python packages not found: pip install 'jde-nav[ros2]' "
                "(or source a ROS 2 environment)")
_MODULES = {
    "rclpy": "rclpy", "node": "rclpy.node", "qos": "rclpy.qos", "clock": "rclpy.clock",
    "executors": "rclpy.executors", "signals": "rclpy.signals",
    "parameter": "rclpy.parameter", "duration": "rclpy.duration",
    "sensor_msgs": "sensor_msgs.msg", "nav_msgs": "nav_msgs.msg",
    "geometry_msgs": "geometry_msgs.msg", "rosgraph_msgs": "rosgraph_msgs.msg",
}
_OPTIONAL = {"diagnostic_msgs": "diagnostic_msgs.msg", "std_msgs": "std_msgs.msg",
             "visualization_msgs": "visualization_msgs.msg", "tf2_msgs": "tf2_msgs.msg"}


class MissingROS(RuntimeError):
    """rclpy or a message package is not importable."""


def load(*needed: str) -> SimpleNamespace:
    """The ROS modules by short name (optional ones: None when absent unless ``needed``)."""
    modules = {}
    for name, module in {**_MODULES, **_OPTIONAL}.items():
        try:
            modules[name] = importlib.import_module(module)
        except ImportError as error:
            if name in _MODULES or name in needed:
                raise MissingROS(f"{INSTALL_HINT}; missing {module} ({error})") from None
            modules[name] = None
    return SimpleNamespace(**modules)


def motor_path_executor(ros: SimpleNamespace) -> object:
    """rclpy's EventsExecutor where there is one (Jazzy and later: its waiting and dispatch
    are C++), the SingleThreadedExecutor otherwise. Measured here on the same scans side by
    side, a scan reached an EventsExecutor's callback 0.4 ms sooner at p50 (0.56 against
    0.93–1.02 ms) and at p90."""
    try:
        experimental = importlib.import_module("rclpy.experimental")
        return experimental.EventsExecutor()
    except (ImportError, AttributeError):
        return ros.executors.SingleThreadedExecutor()


def sensor_qos(ros: SimpleNamespace) -> object:
    """Best effort, keep last 5: what laser drivers publish with (REP-2003 sensor data)."""
    return ros.qos.qos_profile_sensor_data


def reliable_qos(ros: SimpleNamespace, depth: int = 10) -> object:
    """Reliable, volatile, keep last: /odom, /cmd_vel and the like."""
    return ros.qos.QoSProfile(depth=depth, reliability=ros.qos.ReliabilityPolicy.RELIABLE,
                              durability=ros.qos.DurabilityPolicy.VOLATILE,
                              history=ros.qos.HistoryPolicy.KEEP_LAST)


def latched_qos(ros: SimpleNamespace, depth: int = 1) -> object:
    """Reliable and transient local, depth 1: /map as map_server serves it (a late joiner
    gets the last map); /tf_static with a depth of 100, as tf2's static listener."""
    return ros.qos.QoSProfile(depth=depth, reliability=ros.qos.ReliabilityPolicy.RELIABLE,
                              durability=ros.qos.DurabilityPolicy.TRANSIENT_LOCAL,
                              history=ros.qos.HistoryPolicy.KEEP_LAST)


def seconds(ros_time: object) -> float:
    """An rclpy Time or a builtin_interfaces/Time as seconds."""
    if hasattr(ros_time, "nanoseconds"):
        return ros_time.nanoseconds * 1e-9
    return ros_time.sec + ros_time.nanosec * 1e-9
