"""jde-ctl: argument checks without a stack, the status table against toy schemas, and goal /
cancel / trace against the full stack."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from harness.stack import StackClient, start_stack
from operator_tools import ctl
from robot_interface.messages import Pose
from tests.conftest import REPO, Processes, wait_until

TOYS = "harness.toy_schemas"


def run_ctl(endpoint: str, robot: str, *args: str, timeout: float = 90.0,
            stdin: str | None = None) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, JDE_ROUTER=endpoint, JDE_ROBOT=robot, PYTHONPATH=str(REPO))
    return subprocess.run([sys.executable, "-m", "operator_tools.ctl", *args], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=timeout, input=stdin)


def one_line_error(result: subprocess.CompletedProcess[str] | tuple[int, str]) -> str:
    stderr = result.stderr if hasattr(result, "stderr") else result[1]
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    return lines[0]


@pytest.mark.parametrize("argv, words", [
    (["goal", "1", "nan"], "not a finite number"),
    (["goal", "abc", "2"], "not a number"),
    (["goal", "1", "inf"], "not a finite number"),
    (["goal", "1"], "required"),
    (["goal", "1", "2", "--timeout", "0"], "must be > 0"),
    (["trace"], "--out"),
    (["fly"], "invalid choice"),
])
def test_bad_arguments_give_one_line_and_exit_2(argv, words, capsys):
    with pytest.raises(SystemExit) as exit_info:
        ctl.main(argv)
    assert exit_info.value.code == 2
    line = one_line_error((2, capsys.readouterr().err))
    assert line.startswith("jde-ctl") and words in line


def test_no_stack_is_a_bounded_one_line_error(tmp_path):
    started = time.monotonic()
    result = run_ctl("tcp/127.0.0.1:9", "nobody", "status", timeout=30)
    assert result.returncode == 2
    assert "is `jde up` running?" in one_line_error(result)
    assert time.monotonic() - started < 15
    result = run_ctl("nonsense", "nobody", "goal", "1", "2")
    assert result.returncode == 2 and "bad router endpoint" in one_line_error(result)


def test_status_shows_states_and_dead_schemas(processes: Processes, router_endpoint, robot,
                                              tmp_path: Path):
    result = run_ctl(router_endpoint, robot, "status")
    assert result.returncode == 2 and "no runtime" in one_line_error(result)
    ready = tmp_path / "ready"
    ready.touch()
    processes.start("runtime", "jde_runtime.transport.runtime_service", "--external-router")
    processes.start("parent", "jde_runtime.transport.schema_cli", "parent", "--class",
                    f"{TOYS}:ToyParent",
                    "--clock", "wall", "--param", "period=0.05", "--param", "children=kid",
                    "--param", "priority=kid")
    kid = processes.start("kid", "jde_runtime.transport.schema_cli", "kid", "--class",
                          f"{TOYS}:ToyChild",
                          "--clock", "wall", "--param", "period=0.05",
                          "--param", f"ready_file={ready}", "--param", "v=0.5")

    def table() -> dict[str, list[str]]:
        out = run_ctl(router_endpoint, robot, "status").stdout.splitlines()
        return {row.split()[0]: row.split() for row in out[2:] if row.strip()}

    wait_until(lambda: {"parent", "kid"} <= set(table()), 30, interval=0.3,
               what="both schemas in the status table")
    env_request = [sys.executable, "-c",
                   "import sys, zenoh\n"
                   "from jde_runtime.wire.keys import Keys\n"
                   "from jde_runtime.wire.runtime_messages import ActivationRequest\n"
                   "from jde_runtime.transport.zenoh_session import ZenohSettings, make_config\n"
                   "s = zenoh.open(make_config(ZenohSettings(router=sys.argv[1])))\n"
                   "s.put(Keys(sys.argv[2]).runtime_request, ActivationRequest("
                   "requester='', target='parent', action='wake').encode())\n"
                   "s.close()\n", router_endpoint, robot]
    subprocess.run(env_request, cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO)),
                   check=True, timeout=30)
    rows = wait_until(lambda: (t := table()).get("kid", [None] * 3)[2] == "ACTIVE" and t, 15,
                      interval=0.3, what="kid ACTIVE in the table")
    result = run_ctl(router_endpoint, robot, "status")
    assert result.returncode == 0
    assert "motors: kid" in result.stdout.splitlines()[0]
    assert rows["parent"][2] == "ACTIVE" and rows["parent"][-1] == "alive"
    assert rows["kid"][3] == "parent"  # indented under its parent, parent column set
    assert int(rows["kid"][5]) > 0  # iterations

    kid.send_signal(signal.SIGKILL)
    rows = wait_until(lambda: (t := table()).get("kid", [""])[-1] == "DEAD" and t, 10,
                      interval=0.3, what="kid shown DEAD")
    assert rows["kid"][2] == "SLEPT"
    assert rows["parent"][-1] == "alive"


@pytest.fixture
def stack(processes: Processes, client, robot, tmp_path):
    start_stack(processes, "small", rate=10.0, trace_dir=str(tmp_path / "traces"))
    with StackClient(client, robot) as stack_client:
        stack_client.wait_ready()
        yield stack_client


def test_goal_cancel_and_trace_on_the_stack(stack: StackClient, router_endpoint, robot,
                                            tmp_path: Path, capsys):
    stack.reset((1.5, 1.5, 0.0))
    # Outside the map: refused before anything is sent; the robot does not move.
    result = run_ctl(router_endpoint, robot, "goal", "30", "2")
    assert result.returncode == 2 and "outside the map" in one_line_error(result)
    # Inside the box obstacle: Navigation refuses the goal with its reason.
    result = run_ctl(router_endpoint, robot, "goal", "3.0", "5.5")
    assert result.returncode == 1 and "inside an obstacle" in one_line_error(result)
    pose = stack.last_pose()
    assert abs(pose.x - 1.5) < 0.05 and abs(pose.y - 1.5) < 0.05

    result = run_ctl(router_endpoint, robot, "goal", "4.0", "2.0", "--wait", "--timeout", "60")
    assert result.returncode == 0, result.stderr
    assert "arrived at (4, 2)" in result.stdout
    assert "driving" in result.stdout and "m left" in result.stdout
    pose = stack.last_pose()
    assert abs(pose.x - 4.0) < 0.6 and abs(pose.y - 2.0) < 0.6

    figure = tmp_path / "fig.png"
    result = run_ctl(router_endpoint, robot, "trace", "--out", str(figure))
    assert result.returncode == 0, result.stderr
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    # A long run cancelled by another jde-ctl (in-process here, so that it is quick enough at
    # 10x real time): the waiting one reports it, the robot stops.
    stack.reset((1.0, 7.0, 0.0))
    env = dict(os.environ, JDE_ROUTER=router_endpoint, JDE_ROBOT=robot, PYTHONPATH=str(REPO))
    waiting = subprocess.Popen([sys.executable, "-m", "operator_tools.ctl", "goal", "9.0", "1.0",
                                "--wait"], cwd=REPO, env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        mark = stack.mark()
        wait_until(lambda: any(s.phase == "driving" and s.goal_id > 1000
                               for s in stack.since(mark, "statuses")), 30,
                   what="the long run driving")
        assert ctl.main(["cancel", "--router", router_endpoint, "--robot", robot]) == 0
        assert "cancelled" in capsys.readouterr().out
        _, stderr = waiting.communicate(timeout=20)
        assert waiting.returncode == 1
        assert "cancelled" in stderr
    finally:
        if waiting.poll() is None:
            waiting.kill()
            waiting.wait(5)
    wait_until(lambda: abs(stack.last_pose().v) < 0.05, 10, what="the robot stopped")


def test_a_second_goal_preempts_the_first_and_a_cancel_ends_it(processes: Processes, client,
                                                               robot, router_endpoint):
    """Three jde-ctl processes: the first follows its goal until a second's goal preempts it
    (at 1x real time, so that a run outlasts a jde-ctl's start), a third cancels that one."""
    start_stack(processes, "small", rate=1.0)
    env = dict(os.environ, JDE_ROUTER=router_endpoint, JDE_ROBOT=robot, PYTHONPATH=str(REPO))

    def waiting_goal(x: str, y: str) -> subprocess.Popen[str]:
        return subprocess.Popen([sys.executable, "-m", "operator_tools.ctl", "goal", x, y,
                                 "--wait"], cwd=REPO, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)

    with StackClient(client, robot) as stack:
        stack.wait_ready()
        stack.reset((1.0, 7.0, 0.0))

        def driving_to(mark: dict[str, int], x: float, y: float) -> None:
            wait_until(lambda: any(s.phase == "driving" and (s.goal_x, s.goal_y) == (x, y)
                                   and len(s.goal) == 32 for s in stack.since(mark, "statuses")),
                       60, what=f"the run to ({x:g}, {y:g}) driving")

        first = second = None
        try:
            mark = stack.mark()
            first = waiting_goal("9.0", "1.0")
            driving_to(mark, 9.0, 1.0)
            assert first.poll() is None  # positive control: it follows its goal
            mark = stack.mark()
            second = waiting_goal("8.5", "6.5")
            _, stderr = first.communicate(timeout=60)
            assert first.returncode == 1 and "preempted by a newer goal" in stderr, stderr
            driving_to(mark, 8.5, 6.5)
            assert second.poll() is None
            cancel = run_ctl(router_endpoint, robot, "cancel")
            assert cancel.returncode == 0 and "cancelled" in cancel.stdout
            _, stderr = second.communicate(timeout=30)
            assert second.returncode == 1, stderr
            assert "cancelled" in stderr and "preempted" not in stderr, stderr
        finally:
            for waiting in (first, second):
                if waiting is not None and waiting.poll() is None:
                    waiting.kill()
                    waiting.wait(5)
        wait_until(lambda: abs(stack.last_pose().v) < 0.05, 10, what="the robot stopped")


def test_teleop_from_a_script_drives_the_intruder(stack: StackClient, client, router_endpoint,
                                                  robot):
    poses: list[Pose] = []
    subscriber = client.declare_subscriber(
        stack.keys.intruder_pose, lambda sample: poses.append(Pose.decode(
            sample.payload.to_bytes())))
    try:
        stack.reset((1.5, 1.5, 0.0), intruder=(7.0, 2.0, 0.0))
        wait_until(lambda: poses, 10, what="an intruder pose")
        result = run_ctl(router_endpoint, robot, "teleop",
                         stdin="v 0.8\n# comment\nwait 1.5\nstop\nwait 0.5\nquit\n")
        assert result.returncode == 0, result.stderr
        assert poses[-1].x > 7.5 and abs(poses[-1].v) < 0.05  # drove forward, then stopped
        result = run_ctl(router_endpoint, robot, "teleop", stdin="v fast\n")
        assert result.returncode == 2 and "stdin line 1" in one_line_error(result)
    finally:
        subscriber.undeclare()


def test_what_keeps_navigation_silent_is_said_whole(monkeypatch):
    """The cause of a StackError without its hint: an endpoint's ':' is no separator."""
    def no_runtime(session, keys, router):  # noqa: ANN001, ANN202
        raise ctl.client.StackError(f"no runtime at {router} for robot 'r': is `jde up` "
                                    "running?")

    monkeypatch.setattr(ctl.client, "navigation_info", no_runtime)
    settings = ctl.ZenohSettings(router="tcp/127.0.0.1:7447", robot="r")
    trouble = ctl._navigation_trouble(None, ctl.Keys("r"), settings)  # type: ignore[arg-type]
    assert trouble == "no runtime at tcp/127.0.0.1:7447 for robot 'r'"
