"""``jde up --ros2 robot``: the whole stack drives a ROS 2 robot (tests/ros2_diffdrive.py, its
own rclpy process: a differential drive with inertia, a ray-cast laser and a person walking
across) through the small map's door to its goal, without contact, and draws Fig. 5."""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy", reason="the ros2 extra is not installed (pip install -e '.[ros2]')")

from harness.processes import REPO, free_port  # noqa: E402
from services import up  # noqa: E402
from services.launch import stop_processes  # noqa: E402
from tests.ros2_rig import next_domain, ros_env  # noqa: E402

GOAL = (8.5, 6.5)
RUN_WAIT_S = 240.0  # s wall: start (first compile), a 15-30 s run, the figure


def test_ros2_robot_excludes_what_only_the_simulator_does(capsys):
    for extra in (["--rate", "2"], ["--lockstep"], ["--no-sim"], ["--intruder", "1", "1", "0"]):
        assert up.main(["up", "--ros2", "robot", *extra]) == up.EXIT_USAGE
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--ros2 robot" in err[0] and extra[0] in err[0]
    # The positive control: the same stack spec is valid without them.
    parser_args = up.build_parser().parse_args(["up", "--ros2", "robot", "--map", "small"])
    up.validate(parser_args)


def test_up_puts_the_exposed_topics_under_jde_beside_a_ros2_robot():
    def expose_args(*parts: str) -> tuple[str, ...]:
        argv = ["up", "--map", "small"] + [arg for part in parts for arg in ("--ros2", part)]
        args = up.build_parser().parse_args(argv)
        options = up.StackOptions(router=args.router, robot=args.robot, map="small",
                                  sim="robot" not in parts, ros2_robot="robot" in parts)
        specs = {spec.name: spec for spec in up.process_specs(args, options)}
        assert ("ros2" in specs) == ("robot" in parts) and ("sim" in specs) != ("robot" in parts)
        return specs["ros2-expose"].args

    beside = expose_args("robot", "expose")
    assert "__ns:=/jde" in beside and "publish_tf:=false" in beside
    assert "--ros-args" not in expose_args("expose")  # with jde-sim: /scan, /odom, TF


@pytest.mark.slow
def test_jde_up_drives_a_ros2_robot_through_the_door(tmp_path: Path, robot: str) -> None:
    env = {**os.environ, **ros_env(next_domain()), "PYTHONPATH": str(REPO)}
    drive_log = tmp_path / "diffdrive.log"
    with open(drive_log, "wb") as out:
        drive = subprocess.Popen(
            [sys.executable, "-m", "tests.ros2_diffdrive", "--map", "small", "--pose", "1.5",
             "1.5", "0", "--walker", "7.5", "1.0", "7.5", "7.0", "0.4"],
            cwd=REPO, env=env, stdout=out, stderr=subprocess.STDOUT)
    figure = tmp_path / "run.png"
    try:
        done = subprocess.run(
            [sys.executable, "-m", "services.jde", "up", "--ros2", "robot", "--map", "small",
             "--router", f"tcp/127.0.0.1:{free_port()}", "--robot", robot, "--goal",
             *map(str, GOAL), "--figure", str(figure), "--once", "--health-period", "5"],
            cwd=tmp_path, env=env, capture_output=True, text=True, timeout=RUN_WAIT_S)
    finally:
        stop_processes([drive])
    log = drive_log.read_text()
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert "arrived" in done.stdout and figure.stat().st_size > 10_000
    assert "CONTACT" not in log, log[-2000:]
    x, y = map(float, re.findall(r"POSE (\S+) (\S+)", log)[-1])
    assert math.hypot(x - GOAL[0], y - GOAL[1]) < 0.6  # the robot is there, not only the stack
    assert "robot stopped: the bridge is stopping" in done.stdout
