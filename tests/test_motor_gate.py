"""The runtime's motor gate between real Zenoh sessions: the owner's genuine command reaches
the motors as it came (its bytes, without its MAC); one claiming another source is re-stamped
with its sender's name; one without its sender's MAC goes nowhere."""

from __future__ import annotations

import contextlib
import secrets

import zenoh

from jde_runtime.core.hierarchy import Hierarchy
from jde_runtime.core.states import SchemaKind
from jde_runtime.security.authenticity import Signed, Signer, Verifier
from jde_runtime.transport.motor_gate import MotorGate
from jde_runtime.wire.keys import OPERATOR, Keys
from jde_runtime.wire.runtime_messages import MotorCommand
from tests.conftest import wait_until


def test_the_owners_command_goes_on_unchanged_and_a_false_source_is_restamped(
        client: zenoh.Session, robot: str):
    keys = Keys(robot)
    hierarchy = Hierarchy(lambda *_: None, lambda *_: None)
    hierarchy.appeared("drv", SchemaKind.ACTUATION, 0.1, {})
    hierarchy.request(OPERATOR, "drv", "wake", {})
    hierarchy.report("drv", preconditions=True, stamp=0.0, wall=0.0, duration=0.0,
                     reported_state=hierarchy.schemas["drv"].state)
    nonce = secrets.token_hex(16)
    signer, verifier = Signer(nonce), Verifier(nonce)
    gate = MotorGate(keys, hierarchy, 2.0, lambda name, message, key: verifier.check(message),
                     lambda: 0.0, lockstep=False)
    heard: list[tuple[bytes, bytes | None]] = []  # (payload, attachment) at the motors
    with contextlib.ExitStack() as entities:
        entities.enter_context(client.declare_subscriber(keys.motors, lambda s: heard.append(
            (s.payload.to_bytes(), s.attachment.to_bytes() if s.attachment else None))))
        motors = entities.enter_context(client.declare_publisher(keys.motors))
        gate.start(motors, motors)
        entities.callback(gate.stop)
        with gate.lock:
            gate.update_owner()
        assert gate.owner == "drv"
        key = keys.schema_motors("drv")

        def submit(command: MotorCommand, attachment: bytes | None = None) -> bytes:
            raw = command.encode()
            gate.submit("drv", command, Signed(key, raw, attachment or signer.attachment(
                key, raw)))
            return raw

        genuine = submit(MotorCommand(v=0.5, w=-0.25, source="drv", stamp=3.5, seq=7))
        forged = submit(MotorCommand(v=9.0, w=0.0, source="drv", seq=8), attachment=b"0" * 40)
        claiming = submit(MotorCommand(v=0.3, w=0.1, source="navigation", stamp=4.0, seq=9))
        wait_until(lambda: len(heard) >= 2, 5, what="the two genuine commands forwarded")
    assert heard[0] == (genuine, None)  # as it came, without the schema's MAC
    # The forged one, put between the two, never came: no MAC, no motors.
    assert len(heard) == 2 and forged not in (payload for payload, _ in heard)
    assert heard[1][0] != claiming
    assert MotorCommand.decode(heard[1][0]) == MotorCommand(v=0.3, w=0.1, source="drv",
                                                            stamp=4.0, seq=9)
