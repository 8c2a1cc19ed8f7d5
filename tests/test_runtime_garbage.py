"""Garbage on every key the runtime listens to: it drops, counts, logs briefly, keeps working."""

from __future__ import annotations

import random

import msgpack
import zenoh

from jde_runtime.wire.keys import Keys
from tests.conftest import wait_until
from tests.test_runtime import start_child, start_parent, start_runtime, wait_alive

GARBAGE = [
    b"",
    b"\xc1",  # a byte msgpack never uses
    b"\x92\x01",  # truncated array
    msgpack.packb([1, 2, 3]),
    msgpack.packb({"name": 5, "iteration": "x"}),
    msgpack.packb({"requester": "", "target": "parent", "action": "explode", "params": {}}),
    msgpack.packb({"requester": "", "target": "../../etc", "action": "wake", "params": {}}),
    msgpack.packb({"requester": "", "target": "parent", "action": "wake",
                   "params": {"x": {"nested": 1}}}),
    msgpack.packb({"v": float("nan"), "w": 0.0}),
    msgpack.packb({"v": 1e9, "w": 0.0}),
    msgpack.packb({"name": "a", "iteration": 1, "stamp": -5.0}),
    msgpack.packb({"name": "a", "iteration": 1, "stamp": 1.0, "state": "DANCING"}),
    msgpack.packb({"name": "b", "iteration": 1, "stamp": 1.0}),  # report under a's key
    b"\xdd\xff\xff\xff\xff",  # claims a 4-billion-element array
    bytes(8 * 1024 * 1024),  # 8 MB of zeros
]


def test_runtime_survives_garbage(processes, observer, client, robot, tmp_path):
    keys = Keys(robot)
    ready = tmp_path / "a.ready"
    ready.touch()
    start_runtime(processes)
    start_parent(processes, "parent", "a", "a")
    start_child(processes, "a", ready, 1.0)
    wait_alive(observer, {"parent", "a"})

    rng = random.Random(7)
    targets = [keys.runtime_request, keys.schema_report("a"), keys.schema_report("ghost"),
               keys.schema_motors("a"), keys.schema_command("a"), keys.state("a")]
    payloads = GARBAGE + [rng.randbytes(rng.randrange(1, 4096)) for _ in range(200)]
    for key in targets:
        for payload in payloads:
            # BLOCK: every payload reaches the runtime, none is shed under load.
            client.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
    # A liveliness token that no schema stands behind, and one that answers describe with junk.
    junk_describe = client.declare_queryable(keys.schema_describe("liar"),
                                             lambda query: query.reply(query.key_expr, b"\x00junk"))
    tokens = [client.liveliness().declare_token(keys.schema_alive(name))
              for name in ("phantom", "liar")]
    for payload in GARBAGE[:6]:
        # The worker may still be draining the garbage queued above: a generous timeout.
        replies = list(client.get(keys.runtime_tree, payload=payload, timeout=15.0))
        assert replies and all(reply.ok is not None for reply in replies)

    expected = 4 * len(payloads) - 10  # 4 runtime keys; a few payloads decode but are refused
    tree = wait_until(lambda: (t := observer.tree()) and t.dropped_messages >= expected and t,
                      20.0, what="the runtime to count the dropped messages")
    assert {"parent", "a"} <= {s.name for s in tree.schemas}
    assert "phantom" not in {s.name for s in tree.schemas}

    # Still working: the hierarchy wakes and selects as before.
    observer.request("parent", "wake")
    wait_until(lambda: observer.state("a") == "ACTIVE", 10.0, what="a ACTIVE after the garbage")
    runtime = processes.started[0][1]
    assert runtime.poll() is None
    log = processes.log("runtime")
    assert "Traceback" not in log
    dropped_lines = log.count("dropped invalid message")
    assert 0 < dropped_lines < 100, f"{dropped_lines} log lines for the garbage: not rate-limited"
    for token in tokens:
        token.undeclare()
    junk_describe.undeclare()
