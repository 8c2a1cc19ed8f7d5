"""ROS 2 scan → command latency through ``jde ros2 robot`` and the stack, against bare rclpy
hops with the same QoS measured in the same run, twice.

Each round: a ROS 2 robot (tests/ros2_diffdrive.py, its own rclpy process, on the office map)
publishes /scan (sensor data QoS) and takes TwistStamped on /cmd_vel (reliable); the bridge
stamps each command with its scan's stamp, so the robot measures, per scan, its publication →
the Twist computed from it (the ROS figure); the bridge (``-v``) logs, per command, the
stack's own part of it (its scan's publication on Zenoh → the gated command back), paired by
the scan's stamp, and its own work on the scan (ROS callback → Zenoh put) and on the command
(Zenoh arrival → Twist published): what it adds beyond that is its two ROS hops. The stack
is ``jde up --no-sim`` with the bridge beside it (``--stamped``), driving a goal down the
corridor with VFF's security rectangle widened as in e2e_bench.py, so VFF (whose commands
carry their scan's stamp) drives all along.
The baseline, in the same run, from the same robot: each scan is also sent on /hop_scan to a
bare rclpy relay (a process of its own, at the bridge's real-time priority) that answers at
once with a TwistStamped of the same stamp on /hop_cmd (the QoS of /scan in, of /cmd_vel
out): two bare hops, timed by the robot as it times its commands.

Target: what the bridge adds per command (ROS − the stack's own part, same scan) ≤ the relay's
round trip (two bare hops), at p50 and at p99: at most the two hops it inserts. Both figures
are per scan, from the same command, so whatever the stack's part holds (VFF iterates on each
scan as it arrives, so a ROS laser's scans no longer wait up to a period for VFF's grid)
cancels out of the bridge's addition.

    python benchmarks/ros2_bench.py [--seconds 30] [--rounds 2]
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.e2e_bench import VFF_BUSY
from bringup.composition import SCHEMAS
from harness.processes import free_port, poll
from jde_runtime.plumbing.process import set_realtime
from jde_runtime.transport.zenoh_session import ZenohSettings
from jde_runtime.wire.keys import Keys
from operator_tools.client import connect, missing
from operator_tools.goal_follower import new_goal, put_goal
from ros2_bridge.robot_args import PARAMETERS
from supervisor.supervision import stop_processes

START, GOAL = ("2", "12.25", "0"), (37.0, 3.0)  # office: west corridor end → lab E2
STACK_LINE = re.compile(r"command of the scan stamped ([\d.]+): ([\d.]+) ms in the stack, "
                        r"([\d.]+) ms in the bridge")
SCAN_LINE = re.compile(r"scan stamped ([\d.]+): ([\d.]+) ms in the bridge")


def relay() -> None:
    """The bare relay (``--relay``): every /hop_scan answered at once by a TwistStamped with
    its stamp on /hop_cmd, the QoS of /scan in and of /cmd_vel out: two bare rclpy hops."""
    import rclpy
    import rclpy.executors
    from geometry_msgs.msg import TwistStamped
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import LaserScan
    rclpy.init()
    node = Node("hop_relay")
    out = node.create_publisher(TwistStamped, "/hop_cmd",
                                QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))

    def answer(scan: LaserScan) -> None:
        cmd = TwistStamped()
        cmd.header.stamp = scan.header.stamp
        out.publish(cmd)

    node.create_subscription(LaserScan, "/hop_scan", answer, qos_profile_sensor_data)
    # Like for like: the bridge runs at this real-time priority too (ros2_bridge/robot_args.py).
    set_realtime(int(PARAMETERS["realtime_priority"]), logging.getLogger("jde.bench"))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def percentiles(values: list[float] | np.ndarray) -> tuple[float, float, int]:
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return float("nan"), float("nan"), 0
    p50, p99 = np.percentile(values, [50, 99])
    return float(p50), float(p99), int(values.size)


def one_round(number: int, seconds: float, work: Path) -> bool:
    domain = 60 + number + os.getpid() % 20
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONPATH=str(REPO), PYTHONUNBUFFERED="1")
    os.environ.update(ROS_DOMAIN_ID=env["ROS_DOMAIN_ID"],
                      ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    router, robot = f"tcp/127.0.0.1:{free_port()}", f"bench{number}"
    latencies = work / f"ros{number}.txt"
    common = ["--router", router, "--robot", robot]
    params = work / "vff_busy.yaml"
    # As jde up --ros2 robot runs it: VFF iterates on each scan as it arrives.
    params.write_text("vff:\n" + "".join(f"  {item.replace('=', ': ')}\n"
                                         for item in (*VFF_BUSY, "iterate_on_scan=true")))
    logs = [open(work / f"{name}{number}.log", "wb")  # noqa: SIM115 - closed below
            for name in ("up", "bridge", "drive", "relay")]
    python = sys.executable
    started = [
        subprocess.Popen([python, "-m", "bringup.jde", "up", "--no-sim", "--health-period",
                          "0", "--params", str(params), *common], env=env, cwd=work, stdout=logs[0],
                         stderr=subprocess.STDOUT),
        subprocess.Popen([python, "-m", "ros2_bridge.robot", "-v", "--stamped", "--map", "office",
                          *common], env=env, stdout=logs[1], stderr=subprocess.STDOUT),
        subprocess.Popen([python, "-m", "tests.ros2_diffdrive", "--map", "office", "--pose",
                          *START, "--walker", "39", "1", "39", "2", "0", "--stamped",
                          "--latency-out", str(latencies)], env=env, cwd=REPO,
                         stdout=logs[2], stderr=subprocess.STDOUT),
        subprocess.Popen([python, __file__, "--relay"], env=env, stdout=logs[3],
                         stderr=subprocess.STDOUT)]
    try:
        settings = ZenohSettings(router=router, robot=robot)
        keys = Keys(robot)
        with connect(settings, wait_s=60.0) as session:
            poll(lambda: not missing(session, keys, list(SCHEMAS), True), 120.0, "the stack")
            put_goal(session, keys, new_goal(*GOAL))
            time.sleep(seconds)
    finally:
        started[2].send_signal(signal.SIGINT)  # the robot writes its latencies on the way out
        with_timeout(started[2])
        stop_processes(started)
        for log in logs:
            log.close()
    rows = np.loadtxt(latencies, ndmin=2) if latencies.exists() else np.zeros((0, 3))
    ros, bare = rows[rows[:, 0] == 0][:, 1:], rows[rows[:, 0] == 1][:, 2]
    bridge_log = (work / f"bridge{number}.log").read_text()
    inbound = {round(float(stamp) * 1e4): float(ms) for stamp, ms in SCAN_LINE.findall(bridge_log)}
    # Per command: (stamp, the stack's part, the bridge's own work in and out).
    stack = [(float(stamp), float(ms), float(out) + inbound.get(round(float(stamp) * 1e4),
                                                                  math.nan))
             for stamp, ms, out in STACK_LINE.findall(bridge_log)]
    pairs = pair(ros, stack)
    r50, r99, rn = percentiles(pairs[:, 0])
    s50, s99, sn = percentiles(pairs[:, 1])
    a50, a99, _ = percentiles(pairs[:, 0] - pairs[:, 1])
    own = pairs[:, 2][np.isfinite(pairs[:, 2])]
    w50, w99, _ = percentiles(own)
    h50, h99, hn = percentiles(bare)
    print(f"round {number}: ROS /scan → /cmd_vel p50 {r50:.2f} ms, p99 {r99:.2f} ms; the "
          f"stack's own part p50 {s50:.2f} ms, p99 {s99:.2f} ms ({rn} commands, of {len(ros)} "
          f"ROS and {len(stack)} stack samples); two bare rclpy hops (the relay) p50 "
          f"{h50:.2f} ms, p99 {h99:.2f} ms ({hn}); of what the bridge adds, its own work "
          f"(scan in, command out; the rest is its two ROS hops) p50 {w50:.2f} ms, p99 "
          f"{w99:.2f} ms")
    met = rn > 0
    for name, added, hop_ms in (("p50", a50, h50), ("p99", a99, h99)):
        ok = added <= hop_ms
        met &= ok
        print(f"  {name}: the bridge adds {added:.2f} ms = {added / hop_ms:.2f} × the two bare "
              f"hops ({hop_ms:.2f} ms): target ≤ 1.00 {'met' if ok else 'NOT met'}")
    return met


def pair(ros: np.ndarray, stack: list[tuple[float, float, float]]) -> np.ndarray:
    """(ROS ms, stack ms, bridge work ms) of the commands both sides measured, matched by the
    scan's stamp (it crossed the stack as float seconds: 0.4 µs steps at today's epoch)."""
    by_stamp = {round(stamp * 1e4): rest for stamp, *rest in stack}
    rows = []
    for stamp, ms in ros:
        key = round(stamp * 1e4)
        found = next((by_stamp[k] for k in (key, key - 1, key + 1) if k in by_stamp), None)
        if found is not None:
            rows.append((ms, *found))
    return np.array(rows, dtype=float).reshape(-1, 3)


def with_timeout(process: subprocess.Popen, timeout: float = 10.0) -> None:
    try:
        process.wait(timeout)
    except subprocess.TimeoutExpired:
        process.kill()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=30.0,
                        help="seconds of driving per round (default %(default)s)")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--logs", metavar="DIR", type=Path,
                        help="keep every process's log there (default: a temporary directory)")
    parser.add_argument("--relay", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.relay:
        relay()
        return 0
    with tempfile.TemporaryDirectory(prefix="ros2-bench-") as temporary:
        work = args.logs or Path(temporary)
        work.mkdir(parents=True, exist_ok=True)
        results = [one_round(n + 1, args.seconds, work) for n in range(args.rounds)]
    print(f"target met in {sum(results)} of {len(results)} rounds")
    return 0


if __name__ == "__main__":
    sys.exit(main())
