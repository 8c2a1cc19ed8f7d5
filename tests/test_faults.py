"""Fault injection, from outside, on a real ``jde up`` stack (office map): processes killed
mid-run, a motor owner stopped, the simulator restarted under the run. Each run must still
arrive without contact (but for a restarted simulator, whose world began again: the goal
fails with that reason), and the robot must never drive without its drivers.

The VFF kill runs in the default set; the others are `slow` (CI runs them)."""

from __future__ import annotations

import contextlib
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

from harness.stack import StackClient
from harness.up_process import REPO, Up, alive
from jde_runtime.config.params import load_all
from jde_runtime.config.robot_body import ROBOT_NODE, RobotSpec
from jde_runtime.transport.zenoh_session import ZenohSettings, make_config
from jde_runtime.wire.codec import MalformedMessage
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import StateChange
from robot_interface.messages import Pose
from tests.conftest import wait_until

START = (2.0, 12.25, 0.0)  # west end of the main corridor
GOAL = (26.0, 12.25)  # 24 m east along it
RATE = 2.0
OUTCOME_WAIT_S = 150.0  # s wall
DRIVERS = ("follow-gradient", "vff", "give-way", "recovery")  # schemas that drive the robot


class Poses:
    """Every pose, and every state change, in the order they arrived on ONE subscriber: the
    runtime hosts the router, so a state change it publishes is on the test's link before any
    pose the simulator sends after it (one link, FIFO); the arrival index is that order."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self.samples: list[Pose | StateChange] = []
        self._lock = threading.Lock()
        self._keys = keys
        self._subscriber = session.declare_subscriber(keys.everything, self._receive)

    def _receive(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        if key == self._keys.pose:
            message_type: type[Pose | StateChange] = Pose
        elif key.startswith(self._keys.any_state[:-1]):
            message_type = StateChange
        else:
            return
        with contextlib.suppress(MalformedMessage):
            message = message_type.decode(sample.payload.to_bytes())
            with self._lock:
                self.samples.append(message)

    def mark(self) -> int:
        with self._lock:
            return len(self.samples)

    def close(self) -> None:
        self._subscriber.undeclare()

    def since(self, mark: int) -> list[Pose | StateChange]:
        with self._lock:
            return self.samples[mark:]

    def poses_since(self, mark: int) -> list[Pose]:
        return [s for s in self.since(mark) if isinstance(s, Pose)]

    def last(self) -> Pose:
        with self._lock:
            return next(s for s in reversed(self.samples) if isinstance(s, Pose))


@pytest.fixture
def stack(tmp_path, robot) -> Iterator[tuple[Up, StackClient, Poses]]:
    up = Up(tmp_path, robot, map_name="office", rate=RATE)
    try:
        up.wait_ready()
        with zenoh.open(make_config(ZenohSettings(router=up.router))) as session:
            keys = Keys(robot)
            with StackClient(session, robot) as client:
                poses = Poses(session, keys)
                client.wait_ready()
                client.reset(START)
                yield up, client, poses
                poses.close()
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


ROBOT = RobotSpec.from_section(load_all()[ROBOT_NODE])  # the body the stack's simulator has
STEP_S = load_all()["simulator"]["dt"]  # s sim time, the physics step


def braked_by(first_held: Pose) -> float:
    """The sim stamp by which the robot is at rest, braking at ``robot.brake`` from the speed
    the first held pose shows (the simulator decelerates at that rate; a step of slack)."""
    assert abs(first_held.v) <= ROBOT.max_speed + 0.01, first_held
    return first_held.stamp + abs(first_held.v) / ROBOT.brake + 2 * STEP_S


def wait_for_stamp(poses: Poses, mark: int, stamp: float, what: str) -> list[Pose]:
    """The poses since ``mark`` once one of them is stamped ``stamp`` or later."""
    return wait_until(lambda: (got := poses.poses_since(mark)) and got[-1].stamp >= stamp and got,
                      30, interval=0.05, what=what)


def assert_braking(held: list[Pose], must_rest: bool) -> None:
    """Held poses only slow down, and are at rest from the braking time on (when they last
    that long; they must when ``must_rest``)."""
    speeds = [round(abs(p.v), 3) for p in held]
    assert all(b <= a + 0.01 for a, b in itertools.pairwise(speeds)), speeds  # braking only
    braked = braked_by(held[0])
    at_rest = [p for p in held if p.stamp > braked]
    assert at_rest or not must_rest, f"no held pose after the braking time {braked:.2f}"
    assert max((abs(p.v) for p in at_rest), default=0.0) < 0.05, speeds


def test_a_killed_vff_holds_the_robot_still_until_it_is_back(stack):
    up, client, poses = stack
    goal_id = drive_until_moving(client, poses)
    mark = poses.mark()
    old = up.pids()["vff"]
    os.kill(old, signal.SIGKILL)
    new = up.wait_restart("vff", 1)
    assert new != old and alive(new)

    # Back: the runtime put the dead one to sleep (SLEPT), then Navigation has woken the new
    # one (the old one's own changes may still arrive after the kill: they come before). The
    # index is in the one stream of poses and state changes, so "before" is the stack's order.
    def woken_again() -> int | None:
        after = poses.since(mark)
        vff = [(i, s.state) for i, s in enumerate(after)
               if isinstance(s, StateChange) and s.name == "vff"]
        dead = next((i for i, state in vff if state == "SLEPT"), None)
        return next((i for i, state in vff if dead is not None and i > dead
                     and state != "SLEPT"), None)

    back = wait_until(woken_again, 30, interval=0.1, what="vff woken again")
    # From the runtime's stop on (it hears the death within milliseconds) no driver's command
    # is applied until VFF is back: after the kill, the poses (a few from before it may arrive
    # late) are the driver's, then the runtime's, braking at robot.brake and at rest once
    # braked, then a driver's again only after VFF's wake in the stream. A restart can beat
    # the braking, so the rest is checked on a held run long enough to reach it when it is.
    after = poses.since(mark)
    first_held = next((i for i, s in enumerate(after) if isinstance(s, Pose)
                       and s.controller not in DRIVERS), None)
    assert first_held is not None, "the robot was never held while vff was down"
    held_run = list(itertools.takewhile(
        lambda s: not isinstance(s, Pose) or s.controller not in DRIVERS, after[first_held:]))
    held = [s for s in held_run if isinstance(s, Pose)]
    driving_again = first_held + len(held_run)
    assert driving_again >= len(after) or driving_again > back, "driven before vff was back"
    assert_braking(held, must_rest=False)
    # Positive control: the same run goes on, driven again, and arrives.
    assert_arrived(client, goal_id)
    assert any(isinstance(s, Pose) and s.controller in DRIVERS
               for s in poses.since(mark)[driving_again:]), "never driven again"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["navigation", "follow-gradient", "build-gradient",
                                  "runtime"])
def test_a_killed_process_is_restarted_and_the_goal_arrives(stack, name):
    """The runtime hosts the router: its restart cuts everybody off, and the goal survives."""
    up, client, poses = stack
    goal_id = drive_until_moving(client, poses)
    os.kill(up.pids()[name], signal.SIGKILL)
    up.wait_restart(name, 1)
    assert_arrived(client, goal_id)


@pytest.mark.slow
def test_jde_ctl_follows_the_goal_through_a_navigation_restart(stack):
    up, client, poses = stack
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
    up, client, poses = stack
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
    up, client, poses = stack
    goal_id = drive_until_moving(client, poses, metres=2.0)
    pid = up.pids()["follow-gradient"]
    mark = poses.mark()
    os.kill(pid, signal.SIGSTOP)
    try:
        # Its command lease holds the motors within 2 periods (tests/test_motor_lease.py): the
        # runtime's stop is applied, and the robot brakes at robot.brake to rest.
        held_from = wait_until(
            lambda: next((p for p in poses.poses_since(mark) if p.controller == "runtime"), None),
            10, interval=0.05, what="the runtime's stop applied")
        # STALE after 5 periods of sim time and 1 s of wall time: the runtime says so.
        tree = wait_until(lambda: (t := client.tree()) and "STALE" in t.motors_held and t, 10,
                          interval=0.1, what="the motors held for a STALE owner")
        assert "follow-gradient" in tree.motors_held
        assert {s.name: s.stale for s in tree.schemas}["follow-gradient"]
        # Still at rest a second of sim time after STALE was seen, nobody driving meanwhile.
        stale_seen = poses.last().stamp
        later = wait_for_stamp(poses, mark, max(stale_seen + 1.0, braked_by(held_from)),
                               "a second of sim time after STALE")
        held = [p for p in later if p.stamp >= held_from.stamp]
        assert all(p.controller == "runtime" for p in held), {p.controller for p in held}
        assert_braking(held, must_rest=True)
    finally:
        os.kill(pid, signal.SIGCONT)  # within the 3 s lease: the same process goes on
    # Positive control: no longer STALE, the owner drives again and the goal arrives.
    wait_until(lambda: (t := client.tree()) and not t.motors_held, 10, interval=0.1,
               what="no longer STALE")
    assert_arrived(client, goal_id)
    assert any(p.controller == "follow-gradient" and p.stamp > stale_seen
               for p in poses.poses_since(mark)), "the owner never drove again"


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
