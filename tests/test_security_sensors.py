"""Attack 3: sensor data have an owner. A second session with the simulator's password
publishes poses at the goal and replays the simulator's own samples while the robot drives
there; Navigation believes only the simulator the runtime names
(jde_runtime/security/sensor_signing.py)."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
from collections.abc import Iterator

import pytest
import zenoh

from jde_runtime.security.sensor_signing import SensorSigner, SensorVerifier
from jde_runtime.wire.keys import Keys
from robot_interface.messages import Pose
from simulator.sim_messages import SimReply, SimReset
from tests.conftest import REPO, wait_until
from tests.secure_stack import SecureStack, start_navigation_stack

START = (1.5, 1.5, 0.0)  # small map, west room
GOAL = (8.0, 4.0)  # east room, through the door
ROGUE = "rogue"  # the controller field of the forged poses: the test tells them apart by it


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[SecureStack]:
    secure = SecureStack(tmp_path_factory.mktemp("secure-sensors"))
    try:
        start_navigation_stack(secure, rate=3, alive_within_s=180)
        yield secure
    finally:
        secure.close()


class RealPoses:
    """The simulator's poses as an observer sees them (the rogue's are told apart by their
    controller field), and the samples kept for the rogue to replay."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self.latest: Pose | None = None
        self.captured: list[tuple[bytes, bytes]] = []  # (payload, attachment)
        self._subscriber = session.declare_subscriber(keys.pose, self._receive)

    def _receive(self, sample: zenoh.Sample) -> None:
        raw = sample.payload.to_bytes()
        pose = Pose.decode(raw)
        latest = self.latest
        if pose.controller == ROGUE or (latest is not None and pose.stamp <= latest.stamp):
            return  # forged, or a replay (the simulator's stamps only increase)
        self.latest = pose
        if len(self.captured) < 200:
            attachment = sample.attachment
            self.captured.append((raw, attachment.to_bytes() if attachment else b""))


def forge(session: zenoh.Session, keys: Keys, real: RealPoses, stop: threading.Event) -> None:
    """Poses at the goal at 50 Hz, stamped like the real ones, and replays of real samples
    taken at the start (each with its genuine signature)."""
    replay = 0
    while not stop.wait(0.02):
        latest = real.latest
        stamp = latest.stamp + 0.01 if latest is not None else 0.0
        session.put(keys.pose, Pose(stamp=stamp, x=GOAL[0], y=GOAL[1],
                                    controller=ROGUE).encode())
        if real.captured:
            payload, attachment = real.captured[replay % len(real.captured)]
            session.put(keys.pose, payload, attachment=attachment or None)
            replay += 1


def test_poses_forged_with_the_simulators_password_never_make_navigation_arrive(
        stack: SecureStack):
    """Main: Navigation reported "arrived" at once while the robot stood at the start."""
    keys = stack.keys
    evaluator = stack.session("evaluator")
    replies = [SimReply.decode(r.ok.payload.to_bytes()) for r in evaluator.get(
        keys.sim_control, payload=SimReset(pose=list(START)).encode(), timeout=3.0)
        if r.ok is not None]
    assert replies and replies[0].ok
    real = RealPoses(stack.session("observer"), keys)
    wait_until(lambda: len(real.captured) >= 20, 20, what="real poses to replay")
    stop = threading.Event()
    rogue = threading.Thread(target=forge, args=(stack.session("sim"), keys, real, stop),
                             daemon=True)
    rogue.start()
    try:
        env = dict(os.environ, PYTHONPATH=str(REPO), JDE_ROUTER=stack.endpoint,
                   JDE_ROBOT="robot", **stack.env("operator"))
        result = subprocess.run([sys.executable, "-m", "operator_tools.ctl", "goal", str(GOAL[0]),
                                 str(GOAL[1]), "--wait", "--timeout", "90"], cwd=REPO, env=env,
                                capture_output=True, text=True, timeout=150)
        at_arrival = real.latest
    finally:
        stop.set()
        rogue.join(timeout=5)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert "arrived" in result.stdout
    # Positive control: the real robot's poses drove it, and it stands at the goal.
    assert at_arrival is not None
    gap = math.hypot(at_arrival.x - GOAL[0], at_arrival.y - GOAL[1])
    assert gap < 1.0, f"Navigation arrived while the robot was {gap:.2f} m from the goal"
    log = stack.log("navigation")
    dropped = f"dropped sensor sample on {keys.pose}"
    assert dropped in log
    assert log.count(dropped) <= 1 + 150 // 5  # at most once per 5 s


def test_a_signature_proves_the_sender_and_no_copy_replays():
    signer, other = SensorSigner(), SensorSigner()
    verifier = SensorVerifier(signer.public_key)
    first = signer.attachment("robot/pose", b"here")
    assert verifier.check("robot/pose", b"here", first) is None  # positive control
    assert verifier.check("robot/pose", b"here", first) is not None  # the same copy again
    assert verifier.check("robot/pose", b"there", signer.attachment("robot/pose", b"here"))
    assert verifier.check("robot/pose", b"x", other.attachment("robot/pose", b"x"))
    assert verifier.check("robot/laser", b"x", signer.attachment("robot/pose", b"x"))
    assert verifier.check("robot/pose", b"x", b"") is not None
    assert verifier.check("robot/pose", b"y", signer.attachment("robot/pose", b"y")) is None
