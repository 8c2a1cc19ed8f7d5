"""Identity beyond the key name, on a secure stack of toy schemas: processes holding the *same*
role's credentials as a live schema (which the ACL cannot tell apart) try to answer for it,
report for it, drive for it and request for it."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest
import zenoh

from harness.observer import Observer
from jde_runtime.wire.runtime_messages import (
    ActivationRequest,
    ArbitrationReply,
    IterationReport,
    MotorCommand,
)
from tests.conftest import wait_until
from tests.secure_stack import ROBOT, SecureStack, counting_queryable, start_toy_hierarchy, tree

KIDS = ("kid-a", "kid-b")
SPEED = {"kid-a": 0.5, "kid-b": 1.5}


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[SecureStack]:
    root = tmp_path_factory.mktemp("secure-toys")
    secure = SecureStack(root, extra_schemas=("parent", *KIDS))
    try:
        secure.start_runtime()
        # The parent answers 50 ms late: the instant rogue's reply always comes before it (the
        # runtime must look at it and refuse it), the 100 ms rogue's after it.
        start_toy_hierarchy(secure, root, KIDS, SPEED, arbitration_delay_s=0.05)
        yield secure
    finally:
        secure.close()


@pytest.fixture(scope="module")
def observer(stack: SecureStack) -> Iterator[Observer]:
    watcher = Observer(stack.session("operator"), ROBOT, "operator")
    try:
        wait_until(lambda: {"parent", *KIDS} <= watcher.alive_schemas(), 60, interval=0.2,
                   what="the toy schemas alive")
        watcher.request("parent", "wake")
        wait_until(lambda: watcher.state("kid-a") == "ACTIVE", 20,
                   what=f"kid-a ACTIVE (states {watcher.states('kid-a')})")
        yield watcher
    finally:
        watcher.close()


def test_rogue_arbitration_replies_are_ignored(stack: SecureStack, observer: Observer):
    key = stack.keys.schema_arbitrate("parent")
    choose_b = ArbitrationReply(winner="kid-b").encode()

    def late(query: zenoh.Query) -> None:
        threading.Timer(0.1, lambda: (query.reply(key, choose_b), query.drop())).start()

    # Both kids are READY, so the runtime asks the parent; it remembers the answer until it
    # commands the parent again (jde_runtime/core/arbitration_memory.py): each modulation below
    # makes it ask anew.
    early_rogue = counting_queryable(stack.session("parent"), key,
                                     lambda query: query.reply(key, choose_b))
    late_rogue = counting_queryable(stack.session("parent"), key, late)
    other_role = counting_queryable(stack.session("operator"), key,
                                    lambda query: query.reply(key, choose_b))
    mark = observer.mark()

    def asked_again() -> bool:
        observer.request("parent", "modulate", priority="kid-a,kid-b")
        time.sleep(0.1)
        return len(late_rogue) >= 10 and len(early_rogue) >= 10

    wait_until(asked_again, 20, what="the rogue queryables asked to arbitrate")
    time.sleep(0.5)  # the late replies of those rounds arrive too
    assert other_role == []  # the ACL never routed a query to the operator's queryable
    events = observer.since(mark)
    assert [e for e in events if e.kind == "state" and e.name == "kid-b"
            and e.value == "ACTIVE"] == []
    assert observer.state("kid-a") == "ACTIVE"
    assert "an arbitration reply from session" in stack.log("runtime")


def test_same_role_rogue_cannot_report_drive_or_request(stack: SecureStack,
                                                        observer: Observer):
    keys = stack.keys
    before = tree(observer.session, observer.keys).refused
    rogue_kid = stack.session("kid-a")
    rogue_parent = stack.session("parent")
    mark = observer.mark()
    deadline = time.monotonic() + 1.5
    while time.monotonic() < deadline:
        # A report whose preconditions fail would take the motors from kid-a if believed.
        for attachment in (None, b"0" * 32):
            rogue_kid.put(keys.schema_report("kid-a"), IterationReport(
                name="kid-a", iteration=1, stamp=1.0, preconditions=False,
                state="ACTIVE").encode(), attachment=attachment)
            rogue_kid.put(keys.schema_motors("kid-a"), MotorCommand(
                v=9.0, w=0.0, source="kid-a").encode(), attachment=attachment)
            rogue_parent.put(keys.schema_request("parent"), ActivationRequest(
                requester="parent", target="kid-a", action="sleep").encode(),
                attachment=attachment)
        time.sleep(0.05)
    time.sleep(0.3)
    events = observer.since(mark)
    forwarded = [e.value for e in events if e.kind == "motors"]
    assert 9.0 not in forwarded
    assert SPEED["kid-a"] in forwarded  # kid-a's own commands still go through
    assert [e for e in events if e.kind == "state" and e.name == "kid-a"] == []
    assert observer.state("kid-a") == "ACTIVE"
    assert tree(observer.session, observer.keys).refused >= before + 30


def test_what_a_reader_sees_of_a_message_forges_nothing(stack: SecureStack, observer: Observer):
    """An observer reads kid-a's motor commands with their attachments; a session with
    kid-a's password then puts its own command with the latest attachment seen (what the
    "secret" nonce was before), and copies of kid-a's own messages (replays)."""
    keys = stack.keys
    seen: list[tuple[bytes, bytes]] = []  # (payload, attachment) of kid-a's commands
    spy = stack.session("observer")
    spy.declare_subscriber(keys.schema_motors("kid-a"), lambda s: seen.append(
        (s.payload.to_bytes(), s.attachment.to_bytes() if s.attachment is not None else b"")))
    wait_until(lambda: len(seen) >= 3, 10, what="kid-a's commands seen by the observer")
    rogue = stack.session("kid-a")
    forged = MotorCommand(v=-0.5, w=1.23, source="kid-a").encode()
    mark = observer.mark()
    sent = 0
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        payload, attachment = seen[-1]
        rogue.put(keys.schema_motors("kid-a"), forged, attachment=attachment)
        rogue.put(keys.schema_motors("kid-a"), payload, attachment=attachment)  # a replay
        sent += 1
        time.sleep(0.05)
    time.sleep(0.3)
    forwarded = [(e.value, e.name) for e in observer.since(mark) if e.kind == "motors"]
    assert sent >= 20
    assert not [v for v, _ in forwarded if v == -0.5], "a forged command reached the motors"
    speeds = [v for v, source in forwarded if source == "kid-a"]
    assert SPEED["kid-a"] in speeds  # kid-a's own commands still go through...
    # ...each once: no replay doubled them (kid-a sends one per 50 ms period).
    assert len(speeds) <= 2.0 / 0.05 + 8, len(speeds)
