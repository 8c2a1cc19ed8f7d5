"""The driver's command lease (jde_runtime/core/motor_lease.py): unit rules, and VFF stopped with
SIGSTOP while in control on a real ``jde up`` stack, the motors held within 0.3 s of sim time
(on liveliness and STALE alone the robot drove on for about a second)."""

from __future__ import annotations

import itertools
import os
import signal
import threading
import time

import pytest
import zenoh

from jde_runtime.core.motor_lease import MotorLease
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import Clock, MotorCommand
from operator_tools import client as operator
from simulator.sim_messages import MoverSpec
from tests.conftest import wait_until
from tests.test_faults import GOAL, START, assert_arrived, stack  # noqa: F401 - the fixture

LEASE_S = 0.3  # s sim time: 2 periods of VFF (0.1 s) + the clock's 20 ms resolution + margin


def lease(periods: float = 2.0) -> tuple[MotorLease, list[int]]:
    stops: list[int] = []
    return MotorLease(periods, threading.Lock(), lambda: stops.append(1)), stops


def test_the_lease_expires_once_after_two_periods_and_a_command_renews_it():
    motors, stops = lease()
    motors.grant("vff", 0.1, now=10.0)
    motors.check(10.19, wait=True)
    assert stops == [] and motors.held() == ""
    motors.check(10.21, wait=True)
    motors.check(10.5, wait=True)
    assert stops == [1] and "vff" in motors.held()  # stopped once, held since
    motors.renew("follow-gradient", 10.6)  # not the owner: renews nothing
    assert "vff" in motors.held()
    motors.renew("vff", 10.6)
    assert motors.held() == ""
    motors.check(10.75, wait=True)
    assert stops == [1]
    motors.check(10.81, wait=True)
    assert stops == [1, 1]


def test_nobody_driving_has_no_lease_and_a_clock_going_back_starts_anew():
    motors, stops = lease()
    motors.grant(None, 0.0, now=0.0)
    motors.check(100.0, wait=True)
    assert stops == []
    motors.grant("vff", 0.1, now=50.0)
    motors.check(0.05, wait=True)  # a simulator reset: time restarts at 0
    motors.check(0.2, wait=True)
    assert stops == []
    motors.check(0.26, wait=True)
    assert stops == [1]


def test_a_held_lock_defers_the_check_on_zenohs_thread():
    motors, stops = lease()
    motors.grant("vff", 0.1, now=0.0)
    with motors._lock:
        motors.check(1.0, wait=False)  # the forwarding path holds it: next clock
    assert stops == []
    motors.check(1.02, wait=False)
    assert stops == [1]


class MotorWatch:
    """Every command the runtime forwards to the base, with the sim clock at its arrival."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self.now = -1.0
        self.commands: list[tuple[float, float, MotorCommand]] = []  # (wall, sim, command)
        self._lock = threading.Lock()
        self._subscribers = [
            operator.subscribe(session, keys.clock, Clock, self._clock),
            operator.subscribe(session, keys.motors, MotorCommand, self._command)]

    def _clock(self, clock: Clock) -> None:
        self.now = clock.stamp

    def _command(self, command: MotorCommand) -> None:
        with self._lock:
            self.commands.append((time.time(), self.now, command))

    def since(self, wall: float) -> list[tuple[float, float, MotorCommand]]:
        with self._lock:
            return [c for c in self.commands if c[0] >= wall]


@pytest.mark.slow
def test_vff_stopped_in_control_is_held_by_its_command_lease(stack):  # noqa: F811
    up, client, poses = stack
    bin_ = MoverSpec(name="bin", shape="circle", size=[0.3], path=[[9.0, 12.1]], speed=0.0)
    client.reset(START, movers=[bin_])  # across the route: VFF takes control before it
    watch = MotorWatch(client.session, client.keys)
    goal_id = client.send_goal(*GOAL)
    wait_until(lambda: (p := poses.last()).controller == "vff" and p.v > 0.1, 60,
               interval=0.02, what="VFF in control, driving")
    pid = up.pids()["vff"]
    before, mark = time.time(), poses.mark()
    os.kill(pid, signal.SIGSTOP)
    stopped_at = time.time()
    try:
        time.sleep(0.6)  # 1.2 s of sim time at x2; STALE needs 1 s of wall time
        tree = client.tree()
    finally:
        os.kill(pid, signal.SIGCONT)
    commands = watch.since(before - 1.0)
    vff = [sim for wall, sim, c in commands if c.source == "vff" and wall <= stopped_at + 0.05]
    assert vff, "no command of VFF forwarded before the stop (positive control)"
    held = [sim for wall, sim, c in commands if c.source == "runtime" and wall > before]
    assert held, "the runtime never stopped the base"
    print(f"motors held {held[0] - vff[-1]:.3f} s of sim time after VFF's last command")
    assert held[0] - vff[-1] <= LEASE_S, (vff[-3:], held[:3])
    assert tree is not None and "vff sent no motor command" in tree.motors_held, tree
    assert not {s.name: s.stale for s in tree.schemas}["vff"]  # the lease, not STALE
    # From the stop on the base only brakes until VFF drives again.
    braking = [p.v for p in poses.poses_since(mark)
               if p.stamp > held[0] + 0.05 and p.controller == "runtime"]
    assert braking and all(b <= a + 0.01 for a, b in itertools.pairwise(braking)), braking
    # Positive control: the same process, resumed, drives again and the goal arrives.
    wait_until(lambda: any(c.source == "vff" for wall, _, c in watch.since(stopped_at + 0.6)),
               20, interval=0.1, what="VFF's commands forwarded again after SIGCONT")
    assert_arrived(client, goal_id)
