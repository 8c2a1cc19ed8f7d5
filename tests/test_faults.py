"""Fault injection, from outside, on a real ``jde up`` stack (office map): processes killed
mid-run, a motor owner stopped, the simulator restarted under the run. Each run must still
arrive without contact (but for a restarted simulator, whose world began again: the goal
fails with that reason), and the robot must never drive without its drivers.

The VFF kill runs in the default set; the others are `slow` (CI runs them)."""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator

import pytest
import zenoh

from harness.observer import Observer
from harness.stack import StackClient
from harness.up_process import REPO, Up, alive
from jde_runtime.transport.zenoh_session import ZenohSettings, make_config
from jde_runtime.wire.keys import Keys
from operator_tools import client as operator
from robot_interface.messages import Pose
from tests.conftest import wait_until

START = (2.0, 12.25, 0.0)  # west end of the main corridor
GOAL = (26.0, 12.25)  # 24 m east along it
RATE = 2.0
OUTCOME_WAIT_S = 150.0  # s wall
DRIVERS = ("follow-gradient", "vff", "give-way", "recovery")  # schemas that drive the robot


class Poses:
    """Every pose with its arrival time (time.time(), as the Observer's events)."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self.samples: list[tuple[float, Pose]] = []
        self._lock = threading.Lock()
        self._subscriber = operator.subscribe(session, keys.pose, Pose, self._add)

    def _add(self, pose: Pose) -> None:
        with self._lock:
            self.samples.append((time.time(), pose))

    def between(self, start: float, end: float) -> list[Pose]:
        with self._lock:
            return [pose for wall, pose in self.samples if start <= wall <= end]

    def since(self, start: float) -> list[tuple[float, Pose]]:
        with self._lock:
            return [(wall, pose) for wall, pose in self.samples if wall >= start]

    def last(self) -> Pose:
        with self._lock:
            return self.samples[-1][1]


@pytest.fixture
def stack(tmp_path, robot) -> Iterator[tuple[Up, StackClient, Observer, Poses]]:
    up = Up(tmp_path, robot, map_name="office", rate=RATE)
    try:
        up.wait_ready()
        with zenoh.open(make_config(ZenohSettings(router=up.router))) as session:
            keys = Keys(robot)
            with StackClient(session, robot) as client:
                observer = Observer(session, robot)
                poses = Poses(session, keys)
                client.wait_ready()
                client.reset(START)
                yield up, client, observer, poses
                observer.close()
    finally:
        up.kill_everything()


def drive_until_moving(client: StackClient, poses: Poses, metres: float = 3.0) -> int:
    goal_id = client.send_goal(*GOAL)
    wait_until(lambda: poses.last().x > START[0] + metres, 60, interval=0.1,
               what=f"the robot {metres} m on its way")
    return goal_id


def assert_arrived(client: StackClient, goal_id: int) -> None:
    status = client.wait_outcome(goal_id, OUTCOME_WAIT_S)
    assert status.phase == "arrived", status
    assert client.collisions == []


def states_after(observer: Observer, name: str, since: int) -> list[tuple[float, str]]:
    return [(e.wall, str(e.value)) for e in observer.since(since)
            if e.kind == "state" and e.name == name]


def test_a_killed_vff_holds_the_robot_still_until_it_is_back(stack):
    up, client, observer, poses = stack
    goal_id = drive_until_moving(client, poses)
    mark = observer.mark()
    old = up.pids()["vff"]
    killed_at = time.time()
    os.kill(old, signal.SIGKILL)
    new = up.wait_restart("vff", 1)
    assert new != old and alive(new)
    # Back: the runtime put the dead one to sleep, knows the new one and Navigation has woken
    # it (the old one's own changes may still arrive after the kill: they come before).
    def woken_again() -> float | None:
        events = states_after(observer, "vff", mark)
        dead_at = next((wall for wall, state in events if state == "SLEPT"), None)
        return next((wall for wall, state in events if dead_at is not None
                     and wall >= dead_at and state != "SLEPT"), None)

    back_at = wait_until(woken_again, 30, interval=0.1, what="vff woken again")
    # From the runtime's stop on (it hears the death within milliseconds) no driver's
    # command is applied until VFF is back: after the kill, the poses (in arrival order, a
    # few from before it may arrive late) are the driver's, then the runtime's, braking
    # (1.8 m/s to rest takes 0.72 s of sim time) and at rest once braked, then a driver's
    # again only once VFF was woken. A restart can beat the braking.
    after = poses.since(killed_at)
    first_held = next((i for i, (_, p) in enumerate(after) if p.controller not in DRIVERS),
                      None)
    assert first_held is not None, "the robot was never held while vff was down"
    held = list(itertools.takewhile(lambda sample: sample[1].controller not in DRIVERS,
                                    after[first_held:]))
    driving_again = after[first_held + len(held):]
    assert not driving_again or driving_again[0][0] >= back_at - 0.05, "driven before vff was back"
    speeds = [abs(p.v) for _, p in held]
    assert all(b <= a + 0.01 for a, b in itertools.pairwise(speeds)), speeds  # braking only
    braked = held[0][1].stamp + 0.72
    assert max((abs(p.v) for _, p in held if p.stamp > braked), default=0.0) < 0.05, speeds
    assert_arrived(client, goal_id)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["navigation", "follow-gradient", "build-gradient",
                                  "runtime"])
def test_a_killed_process_is_restarted_and_the_goal_arrives(stack, name):
    """The runtime hosts the router: its restart cuts everybody off, and the goal survives."""
    up, client, _, poses = stack
    goal_id = drive_until_moving(client, poses)
    os.kill(up.pids()[name], signal.SIGKILL)
    up.wait_restart(name, 1)
    assert_arrived(client, goal_id)


@pytest.mark.slow
def test_jde_ctl_follows_the_goal_through_a_navigation_restart(stack):
    up, client, _, poses = stack
    env = dict(os.environ, PYTHONPATH=str(REPO), JDE_ROUTER=up.router, JDE_ROBOT=up.robot)
    ctl = subprocess.Popen([sys.executable, "-m", "operator_tools.ctl", "goal", str(GOAL[0]),
                            str(GOAL[1]), "--wait", "--timeout", str(OUTCOME_WAIT_S)],
                           env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_until(lambda: poses.last().x > START[0] + 3.0, 60, interval=0.1,
                   what="the robot on its way")
        os.kill(up.pids()["navigation"], signal.SIGKILL)
        out, err = ctl.communicate(timeout=OUTCOME_WAIT_S + 30)
    finally:
        if ctl.poll() is None:
            ctl.kill()
    assert ctl.returncode == 0, out + err
    assert "resuming" in out and "arrived at" in out, out


@pytest.mark.slow
def test_a_restarted_simulator_ends_the_goal_with_that_reason_not_a_teleported_arrival(stack):
    up, client, _, poses = stack
    goal_id = drive_until_moving(client, poses)
    os.kill(up.pids()["sim"], signal.SIGKILL)
    up.wait_restart("sim", 1)
    status = client.wait_outcome(goal_id, OUTCOME_WAIT_S)
    assert (status.phase, status.reason) == ("failed", "simulator_restarted"), status
    # Positive control: in the new world a goal sent again arrives.
    client.reset(START)
    assert_arrived(client, drive_until_moving(client, poses))


@pytest.mark.slow
def test_a_stopped_motor_owner_goes_stale_and_the_robot_stops(stack):
    up, client, observer, poses = stack
    goal_id = drive_until_moving(client, poses, metres=2.0)
    pid = up.pids()["follow-gradient"]
    os.kill(pid, signal.SIGSTOP)
    stopped_at = time.time()
    try:
        # Its command lease holds the motors within 2 periods (tests/test_motor_lease.py);
        # STALE after 5 periods of sim time and 1 s of wall time.
        tree = wait_until(lambda: (t := client.tree()) and "STALE" in t.motors_held and t, 10,
                          interval=0.1, what="the motors held for a STALE owner")
        assert "follow-gradient" in tree.motors_held
        assert {s.name: s.stale for s in tree.schemas}["follow-gradient"]
        time.sleep(max(0.0, stopped_at + 2.2 - time.time()))
        # Silent ≥ 1 s wall → STALE; braking from 1.8 m/s takes 0.36 s at ×2.
        held = poses.between(stopped_at + 1.6, time.time())
        assert held and max(abs(p.v) for p in held) < 0.05
    finally:
        os.kill(pid, signal.SIGCONT)  # within the 3 s lease: the same process goes on
    wait_until(lambda: (t := client.tree()) and not t.motors_held, 10, interval=0.1,
               what="no longer STALE")
    assert_arrived(client, goal_id)


@pytest.mark.slow
def test_the_goal_survives_a_restart_of_an_external_router(tmp_path, robot):
    up = Up(tmp_path, robot, "--external-router", map_name="office", rate=RATE)
    router_command = [sys.executable, str(REPO / "docker" / "router.py"), "--router", up.router]
    log = open(tmp_path / "router.log", "ab")  # noqa: SIM115 - closed below
    router = subprocess.Popen(router_command, stdout=log, stderr=subprocess.STDOUT)
    try:
        up.wait_ready()
        with zenoh.open(make_config(ZenohSettings(router=up.router))) as session, \
                StackClient(session, robot) as client:
            poses = Poses(session, Keys(robot))
            client.wait_ready()
            client.reset(START)
            goal_id = drive_until_moving(client, poses)
            router.kill()
            router.wait(5)
            time.sleep(1.0)  # everybody cut off: the base's watchdog stops it
            router = subprocess.Popen(router_command, stdout=log, stderr=subprocess.STDOUT)
            try:
                assert_arrived(client, goal_id)
            except AssertionError:
                print(up.stdout()[-6000:])
                raise
        assert "resuming navigation as the operator left it" in up.stdout()
    finally:
        up.kill_everything()
        router.kill()
        router.wait(5)
        log.close()
