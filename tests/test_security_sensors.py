"""Attack 3: sensor data have an owner. A second session with the simulator's password
publishes poses at the goal and replays the simulator's own samples while the robot drives
there; Navigation believes only the simulator the runtime names
(jde_runtime/security/sensor_signing.py),
and so do the live view and the runtime (the clock its command lease runs on)."""

from __future__ import annotations

import contextlib
import logging
import math
import struct
import threading
from collections.abc import Callable, Iterator

import pytest
import zenoh

from jde_runtime.security.sensor_gate import SensorGate
from jde_runtime.security.sensor_signing import (
    SensorSigner,
    SensorVerifier,
    sample_digest,
    sample_seq,
)
from jde_runtime.transport.dispatch import Dispatcher
from jde_runtime.transport.zenoh_session import ZenohSettings, make_config
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import Clock, MotorCommand, ServiceOwner, TreeReply
from robot_interface.messages import Pose
from tests.conftest import wait_until
from tests.secure_stack import GOAL, SecureStack, start_navigation_stack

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
    replies = stack.reset(stack.session("evaluator"))
    assert replies and replies[0].ok
    real = RealPoses(stack.session("observer"), keys)
    wait_until(lambda: len(real.captured) >= 20, 20, what="real poses to replay")
    stop = threading.Event()
    rogue = threading.Thread(target=forge, args=(stack.session("sim"), keys, real, stop),
                             daemon=True)
    rogue.start()
    try:
        result = stack.ctl_goal()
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


def test_a_clocks_signature_proves_the_sender_and_what_it_lists_and_no_copy_replays():
    keys = Keys("robot")
    signer, other = SensorSigner(keys), SensorSigner(keys)
    verifier = SensorVerifier(signer.public_key)
    seq = signer.attachment(keys.pose, b"here")
    assert seq is not None and sample_seq(seq) == seq
    first = signer.attachment(keys.clock, b"tick")
    why, listed = verifier.check_clock(keys.clock, b"tick", first)
    assert why is None  # positive control
    assert listed == {sample_digest(keys.pose, seq, b"here")}
    assert sample_digest(keys.pose, seq, b"there") not in listed
    assert sample_digest(keys.laser, seq, b"here") not in listed
    assert verifier.check_clock(keys.clock, b"tick", first)[0] is not None  # the same again
    assert verifier.check_clock(keys.clock, b"tock", signer.attachment(keys.clock, b"tick"))[0]
    assert verifier.check_clock(keys.clock, b"x", other.attachment(keys.clock, b"x"))[0]
    assert verifier.check_clock(keys.laser, b"x", signer.attachment(keys.clock, b"x"))[0]
    assert verifier.check_clock(keys.clock, b"x", b"")[0] is not None
    assert verifier.check_clock(keys.clock, b"y", signer.attachment(keys.clock, b"y")) == (
        None, frozenset())  # nothing published since the last clock
    assert signer.attachment(keys.motors, b"v") is None  # nobody checks it


def test_a_sample_no_genuine_clock_lists_never_reaches_a_handler(
        client: zenoh.Session, router_endpoint: str, robot: str):
    """A reader's sensor gate between real sessions, the test playing the runtime (its tree
    names the simulator's public key) and the simulator: a pose whose digest the next clock
    does not list (main: a forged one with a valid-looking sequence number), a replayed
    genuine pose, and a pose listed by a clock under another key are dropped; the genuine
    poses reach the handler, each before the clock that lists it (positive control). The pose
    handler comes in two steps: each pose is decoded as it arrives, while held, and delivered
    only once admitted."""
    keys = Keys(robot)
    signer, rogue = SensorSigner(keys), SensorSigner(keys)
    tree = TreeReply(owners=[ServiceOwner(key=key, zid="0", name="sim",
                                          public_key=signer.public_key)
                             for key in (keys.clock, keys.laser, keys.pose, keys.collision)])
    seen: list[tuple[str, float]] = []
    stop = threading.Event()
    with contextlib.ExitStack() as entities:
        entities.callback(stop.set)
        entities.enter_context(client.declare_queryable(
            keys.tree, lambda query: query.reply(keys.tree, tree.encode())))
        reader = zenoh.open(make_config(ZenohSettings(router=router_endpoint)))
        entities.callback(reader.close)
        gate = SensorGate(reader, keys, logging.getLogger("test.gate"), stop, closed=True)
        inputs = Dispatcher(reader, entities.enter_context, gate.admit)
        def decode_pose(sample: zenoh.Sample) -> Callable[[], None]:
            x = Pose.decode(sample.payload.to_bytes()).x
            seen.append(("decoded", x))
            return lambda: seen.append(("pose", x))

        inputs.add_prepared(keys.pose, decode_pose)
        inputs.add(keys.clock, lambda s: seen.append(("clock", Clock.decode(
            s.payload.to_bytes()).stamp)))
        stamp = iter(range(1, 10_000))

        def put(key: str, message: Pose | Clock, by: SensorSigner | None = None,
                attachment: bytes | None = None) -> bytes:
            raw = message.encode()
            attachment = attachment or (by or signer).attachment(key, raw)
            client.put(key, raw, attachment=attachment)
            return attachment

        def clock(by: SensorSigner | None = None) -> float:
            at = float(next(stamp))
            put(keys.clock, Clock(stamp=at), by)
            return at

        # The gate admits nothing before it knows the simulator's key: clocks until it does.
        wait_until(lambda: clock() and seen, 10, interval=0.2,
                   what="a genuine clock through the gate")
        ready = clock()  # each clock before it has come by then
        wait_until(lambda: ("clock", ready) in seen, 5, what="the clocks so far")
        seen.clear()
        drops = gate.drops.total
        genuine = Pose(stamp=1.0, x=1.0)
        copy = put(keys.pose, genuine)
        put(keys.pose, Pose(stamp=1.0, x=66.0), attachment=struct.pack("<Q", 10**9))
        first = clock()
        wait_until(lambda: ("clock", first) in seen, 5, what="the clock listing the pose")
        # Both decoded as they came; the forged pose held, never delivered.
        assert seen == [("decoded", 1.0), ("decoded", 66.0), ("pose", 1.0), ("clock", first)]
        client.put(keys.pose, genuine.encode(), attachment=copy)  # a replay
        put(keys.pose, Pose(stamp=2.0, x=77.0), by=rogue)
        clock(by=rogue)  # lists the rogue's pose, signed under a key the runtime never named
        put(keys.pose, Pose(stamp=2.0, x=2.0))
        last = [clock(), clock()]
        wait_until(lambda: ("clock", last[-1]) in seen, 5, what="the genuine clocks")
        assert seen[4:] == [("decoded", 1.0), ("decoded", 77.0), ("decoded", 2.0),  # replay,
                            ("pose", 2.0), ("clock", last[0]), ("clock", last[1])]  # rogue's
        # the forged pose, the replay, the rogue's clock and its pose
        assert gate.drops.total == drops + 4


def test_the_viewer_shows_the_simulators_poses_only(stack: SecureStack):
    """The live view (as the operator) while a rogue with the simulator's password publishes
    poses at the goal: it shows the real robot's (positive control: its pose follows them)
    and never a forged one (main: the rogue's poses were shown)."""
    from viewer.web import Viewer  # the web server's module, only for this test

    keys = stack.keys
    real = RealPoses(stack.session("observer"), keys)
    wait_until(lambda: len(real.captured) >= 20, 20, what="real poses")
    stop = threading.Event()
    rogue = threading.Thread(target=forge, args=(stack.session("sim"), keys, real, stop),
                             daemon=True)
    viewer = Viewer(stack.settings("operator"), stop)
    source = threading.Thread(target=viewer.run_source, daemon=True)
    rogue.start()
    source.start()
    shown: list[Pose] = []
    try:
        wait_until(lambda: (pose := viewer.state.pose) is not None and not shown.append(pose)
                   and len(shown) >= 100, 30, interval=0.03, what="100 looks at the view")
    finally:
        stop.set()
        rogue.join(timeout=5)
        source.join(timeout=10)
    forged = [pose for pose in shown if pose.controller == ROGUE]
    assert not forged, f"the view showed {len(forged)} forged poses of {len(shown)}"
    assert len({pose.stamp for pose in shown}) > 10  # the real ones, as they came


def test_a_forged_clock_never_holds_the_motors(stack: SecureStack):
    """A rogue with the simulator's password publishes clocks 1000 s ahead at 50 Hz while
    the robot drives to a goal: the runtime's command lease, which runs on the clock it reads,
    would stop the base after every command of the driver (main). Only the simulator's
    signed clock counts: the goal is reached (positive control) with the lease quiet."""
    keys = stack.keys
    replies = stack.reset(stack.session("evaluator"))
    assert replies and replies[0].ok
    commands: list[str] = []  # the source of each command the runtime puts to the motors
    stack.session("observer").declare_subscriber(keys.motors, lambda s: commands.append(
        MotorCommand.decode(s.payload.to_bytes()).source))
    clocks: list[Clock] = []
    stack.session("observer").declare_subscriber(keys.clock, lambda s: clocks.append(
        Clock.decode(s.payload.to_bytes())))
    wait_until(lambda: clocks, 10, what="the simulator's clock")
    stop = threading.Event()
    rogue_session = stack.session("sim")

    def forge_clock() -> None:
        while not stop.wait(0.02):
            real = max(c.stamp for c in clocks[-10:] if c.stamp < 500)
            rogue_session.put(keys.clock, Clock(stamp=real + 1000.0, run=clocks[-1].run)
                              .encode())

    rogue = threading.Thread(target=forge_clock, daemon=True)
    rogue.start()
    try:
        result = stack.ctl_goal()
    finally:
        stop.set()
        rogue.join(timeout=5)
    assert result.returncode == 0 and "arrived" in result.stdout, (
        result.stdout[-2000:] + result.stderr[-2000:])
    driven = sum(source not in ("runtime", "") for source in commands)
    stops = commands.count("runtime")
    assert driven > 20, commands[-50:]  # it drove there
    assert stops < 0.2 * driven, f"the runtime stopped the base {stops} times " \
                                 f"for {driven} commands of the drivers"
    assert f"dropped sensor sample on {keys.clock}" in stack.log("runtime")


