"""``jde up --ros2 robot``: the whole stack drives a ROS 2 robot (tests/ros2_diffdrive.py, its
own rclpy process: a differential drive with inertia, a ray-cast laser and a person walking
across) through the small map's door to its goal, without contact, and draws Fig. 5."""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy", reason="the ros2 extra is not installed (pip install -e '.[ros2]')")

from bringup import up  # noqa: E402
from harness.processes import REPO, free_port, poll  # noqa: E402
from jde_runtime.security import acl  # noqa: E402
from jde_runtime.security.credentials import CREDENTIALS_ENV, create  # noqa: E402
from supervisor.supervision import ProcessSpec, stop_processes  # noqa: E402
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


def test_up_runs_a_read_only_expose_under_the_observer_role(tmp_path: Path, capsys) -> None:
    """``--ros2-no-goals``: the expose child gets ``--no-goals`` (before any ROS argument) and,
    under --secrets, the observer's credentials; without it, the operator's (the control)."""
    create(tmp_path / "secrets")

    def expose(*extra: str) -> ProcessSpec:
        args = up.build_parser().parse_args(["up", "--map", "small", "--ros2", "robot", "--ros2",
                                             "expose", "--secrets", str(tmp_path / "secrets"),
                                             *extra])
        up.validate(args)
        options = up.StackOptions(router=args.router, robot=args.robot, map="small", sim=False,
                                  ros2_robot=True)
        return next(spec for spec in up.process_specs(args, options)
                    if spec.name == "ros2-expose")

    def credentials(spec: ProcessSpec) -> str:
        return Path(dict(spec.env)[CREDENTIALS_ENV]).name

    read_only, taking = expose("--ros2-no-goals"), expose()
    assert "--no-goals" in read_only.args[:read_only.args.index("--ros-args")]
    assert credentials(read_only) == f"{acl.OBSERVER}.env"
    assert "--no-goals" not in taking.args and credentials(taking) == f"{acl.OPERATOR_ROLE}.env"
    assert up.main(["up", "--ros2-no-goals"]) == up.EXIT_USAGE
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["jde up: error: --ros2-no-goals needs --ros2 expose"]


def test_behind_a_ros2_robot_vff_iterates_on_each_scan_as_it_arrives():
    def vff_args(robot: bool) -> tuple[str, ...]:
        options = up.StackOptions(router="tcp/127.0.0.1:7447", robot="robot", map="small",
                                  sim=not robot, ros2_robot=robot)
        return next(spec.args for spec in up.stack_specs(options) if spec.name == "vff")

    assert "iterate_on_scan=true" in vff_args(True)
    assert "iterate_on_scan=true" not in vff_args(False)  # jde-sim's scans fall on its grid


@pytest.mark.slow
@pytest.mark.parametrize("secure", [False, True])
def test_jde_up_drives_a_ros2_robot_through_the_door(tmp_path: Path, robot: str,
                                                     secure: bool) -> None:
    """Secure: every process under its own role, the bridge under the simulator's, signing
    the sensor data the schemas then check."""
    secrets = ["--secrets", str(tmp_path / "secrets")] if secure else []
    if secure:
        create(tmp_path / "secrets")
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
            [sys.executable, "-m", "bringup.jde", "up", "--ros2", "robot", "--map", "small",
             "--router", f"tcp/127.0.0.1:{free_port()}", "--robot", robot, "--goal",
             *map(str, GOAL), "--figure", str(figure), "--once", "--health-period", "5",
             *secrets],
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


def _events(log: str, kind: str) -> list[float]:
    return [float(t) for t in re.findall(rf"^{kind} (\S+)$", log, re.MULTILINE)]


@pytest.mark.slow
def test_the_driven_ros2_robot_is_stopped_within_the_lease(tmp_path: Path, robot: str) -> None:
    """The same robot, driven by the whole stack, gets a zero Twist when its /scan goes silent
    (within the input timeout), when the bridge is stopped and when the runtime is SIGKILLed
    (within the lease); it is driven again in between, once the cause is gone."""
    from ros2_bridge.robot_args import PARAMETERS
    lease, inputs = PARAMETERS["command_lease_s"], PARAMETERS["input_timeout_s"]
    slack = 0.4  # s: a tick of the guard (lease / 4), delivery, a loaded machine
    env = {**os.environ, **ros_env(next_domain()), "PYTHONPATH": str(REPO)}
    drive_log, up_log = tmp_path / "diffdrive.log", tmp_path / "up.log"
    with open(drive_log, "wb") as out:
        drive = subprocess.Popen([sys.executable, "-m", "tests.ros2_diffdrive", "--map",
                                  "office", "--pose", "2", "12.25", "0"], cwd=REPO, env=env,
                                 stdout=out, stderr=subprocess.STDOUT)
    with open(up_log, "wb") as out:
        stack = subprocess.Popen(
            [sys.executable, "-m", "bringup.jde", "up", "--ros2", "robot", "--map", "office",
             "--router", f"tcp/127.0.0.1:{free_port()}", "--robot", robot, "--goal", "37",
             "3", "--health-period", "0"], cwd=tmp_path, env=env, stdout=out,
            stderr=subprocess.STDOUT, start_new_session=True)

    def moving_after(at: float) -> float:
        return next((t for t in _events(drive_log.read_text(), "MOVE") if t > at), 0.0)

    def stop_after(at: float) -> float | None:
        return next((t for t in _events(drive_log.read_text(), "ZERO") if t > at), None)

    def driving_at(at: float) -> bool:
        """Whether the robot's last change of motion up to ``at`` was to move."""
        log = drive_log.read_text()
        moves = [t for t in _events(log, "MOVE") if t <= at]
        zeros = [t for t in _events(log, "ZERO") if t <= at]
        return bool(moves) and (not zeros or moves[-1] > zeros[-1])

    def pid(name: str) -> int:
        text = up_log.read_text()
        found = re.findall(rf"{name} \(pid (\d+)", text) + re.findall(
            rf"restarted {name} \(pid (\d+)", text)
        return int(found[-1])

    try:
        began = time.monotonic()
        poll(lambda: moving_after(began), RUN_WAIT_S, "the robot driven by the stack")
        drive.send_signal(signal.SIGUSR1)  # the laser driver hangs
        silent = time.monotonic()
        stopped = poll(lambda: stop_after(silent), 10.0, "a zero Twist for the silent laser")
        assert stopped - silent <= inputs + slack
        drive.send_signal(signal.SIGUSR1)  # back: driven again (the positive control)
        poll(lambda: moving_after(stopped), 30.0, "driven again with the laser back")
        os.kill(pid("ros2"), signal.SIGTERM)  # the bridge stops (jde up restarts it)
        terminated = time.monotonic()
        stopped = poll(lambda: stop_after(terminated), 10.0, "the stopping bridge's zero Twist")
        assert stopped - terminated <= lease + slack
        poll(lambda: moving_after(stopped), 60.0, "driven again by the restarted bridge")
        # Killed while it drives (on a loaded machine the stack may hold it a moment on its
        # own: the runtime's command lease of a late driver).
        poll(lambda: driving_at(time.monotonic()), 30.0, "the robot driving")
        os.kill(pid("runtime"), signal.SIGKILL)
        killed = time.monotonic()
        stopped = killed if not driving_at(killed) else poll(
            lambda: stop_after(killed), 10.0, "a zero Twist for the dead runtime")
        assert stopped - killed <= lease + slack
    finally:
        stop_processes([stack], 30.0, signal.SIGINT)
        stop_processes([drive])
    assert "CONTACT" not in drive_log.read_text()
