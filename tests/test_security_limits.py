"""Floods a reader can make, on a real secure router hosted by the runtime: observers asking
the tree as fast as they can, an operator putting 60 MB requests. Each key has its size
(jde_runtime/transport/limits.py), the runtime answers the tree in batches
(jde_runtime/transport/tree.py) within each role's budget (jde_runtime/transport/query_budget.py)
and hands memory back (jde_runtime/plumbing/memory.py):
the legitimate queries and messages of the same run get through. (On a 2-core machine the
flooders reach ~1.1-1.5 k queries a second each: the 10-30 s stall reported at 3 k a second
was not reproduced on main, where every flooding query is answered; the oversized puts fail
there: they reach the runtime and stay in its memory.)"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest

from jde_runtime.plumbing.memory import TRIM_EVERY_S
from jde_runtime.transport.zenoh_session import RELIABLE_DELIVERY
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import ActivationRequest, StateChange
from tests.conftest import wait_until
from tests.secure_stack import ROBOT, SecureStack, start_toy_hierarchy, tree

FLOOD_S = 5.0
MB = 1024 * 1024


KIDS = ("kid-a", "kid-b")


@pytest.fixture
def stack(tmp_path) -> Iterator[SecureStack]:
    secure = SecureStack(tmp_path, extra_schemas=("parent", *KIDS))
    try:
        secure.start_runtime()
        # A tree worth building and a worker with reports to handle, as in a real stack.
        start_toy_hierarchy(secure, tmp_path, KIDS)
        operator = secure.session("operator")
        wait_until(lambda: (t := tree(operator, secure.lane("operator"))) is not None
                   and {"parent", *KIDS} <= {s.name for s in t.schemas if s.alive}, 60,
                   interval=0.2, what="the toy schemas alive")
        operator.put(secure.keys.runtime_request, ActivationRequest(
            requester="", target="parent", action="wake").encode())
        yield secure
    finally:
        secure.close()


def rss_mib(pid: int) -> float:
    with open(f"/proc/{pid}/status") as status:
        line = next(line for line in status if line.startswith("VmRSS:"))
    return int(line.split()[1]) / 1024


def test_a_tree_query_flood_leaves_the_runtime_answering_others(stack: SecureStack):
    """Two observers flood the common tree key; the operator (on its role's lane, as the
    harness and the benchmarks ask) and a schema (on its own) go on asking, and the schemas
    go on iterating (main: "runtime does not answer", Navigation STALE for a while). The
    floods get their role's budget, no more; the control: the operator asking on the common
    key meanwhile (what the harness did) is starved."""
    operator, kid = stack.session("operator"), stack.session(KIDS[0])
    stale: list[str] = []
    operator.declare_subscriber(stack.keys.any_state, lambda s: stale.append(
        str(s.key_expr)) if StateChange.decode(s.payload.to_bytes()).reason == "STALE" else None)
    floods = [stack.start(f"flood-{i}", "harness.flood", stack.keys.runtime_tree, "0",
                          str(FLOOD_S), "--queries", role="observer") for i in range(2)]
    wait_until(lambda: all("flooding" in stack.log(f"flood-{i}") for i in range(2)), 30,
               what="the floods started")
    lanes = {"operator": (operator, Keys(ROBOT, "operator")), "schema": (kid, Keys(ROBOT, KIDS[0]))}
    answered: dict[str, list[float | bool]] = {lane: [] for lane in lanes}
    deadline = time.monotonic() + FLOOD_S
    common: list[bool] = []  # answered or not, the operator asking on the common key

    def ask_common() -> None:  # on a thread of its own: a query left unanswered waits 1 s
        while time.monotonic() < deadline - 1.0:  # (the floods began a little earlier)
            common.append(tree(operator, stack.keys, timeout=1.0) is not None)
            time.sleep(0.1)

    asker = threading.Thread(target=ask_common)
    asker.start()
    while time.monotonic() < deadline:  # the legitimate queries, during the flood
        for lane, (session, keys) in lanes.items():
            started = time.monotonic()
            answered[lane].append(tree(session, keys, timeout=1.0) is not None
                                  and time.monotonic() - started)
        time.sleep(0.25)
    asker.join()
    assert all(flood.wait(30) == 0 for flood in floods)
    counts = [stack.log(f"flood-{i}").split("queries ")[1].split()[:3] for i in range(2)]
    queries = sum(int(c[0]) for c in counts)
    got = sum(int(c[2]) for c in counts)
    print(f"\nfloods: {queries} tree queries in {FLOOD_S:g} s, {got} answered; " + "; ".join(
        f"the {lane}'s: {sum(a is not False for a in got_)} of {len(got_)} answered, slowest "
        f"{max((a for a in got_ if a is not False), default=0):.3f} s"
        for lane, got_ in answered.items())
          + f"; on the common key: {sum(common)} of {len(common)} answered")
    assert queries > 1000, "the floods did not flood"
    assert len(common) >= 3 and sum(common) <= len(common) // 2, common  # the control
    # The observers' budget: 100 a second and a burst of 100 (params.yaml), not every query.
    assert got <= 100 * (FLOOD_S + 2) + 100, f"{got} flooding queries answered"
    for lane, got_ in answered.items():
        assert sum(a is False for a in got_) <= 1, (lane, got_)
        assert tree(*lanes[lane], timeout=1.0) is not None  # and right after
    assert not stale, f"STALE during the flood: {stale}"


def test_oversized_puts_on_small_keys_are_dropped_and_memory_stays(stack: SecureStack):
    keys = stack.keys
    runtime_pid = stack.processes.started[0][1].pid
    heard: list[int] = []
    fields: list[int] = []
    observer = stack.session("observer")
    observer.declare_subscriber(keys.runtime_request,
                                lambda s: heard.append(len(s.payload.to_bytes())))
    observer.declare_subscriber(keys.stimulus("gradient"),
                                lambda s: fields.append(len(s.payload.to_bytes())))
    operator = stack.session("operator")
    small = ActivationRequest(requester="", target="navigation", action="wake").encode()
    operator.put(keys.runtime_request, small)
    wait_until(lambda: heard, 10, what="the operator's request delivered (positive control)")
    before = rss_mib(runtime_pid)
    flood = stack.start("flood", "harness.flood", keys.runtime_request, "60", str(FLOOD_S),
                        role="operator")
    assert flood.wait(60) == 0
    puts = int(stack.log("flood").split("puts ")[1].split()[0])
    # Memory returns after the flood: within two of the runtime's trims (every 2 s) of the
    # last put reassembled and dropped (a fixed 1 s after caught a trim or not by its phase).
    settled: list[float] = []
    poll_until = time.monotonic() + 2 * TRIM_EVERY_S + 1.0
    while time.monotonic() < poll_until and not (settled and settled[-1] - before < 20):
        time.sleep(0.2)
        settled.append(rss_mib(runtime_pid))
    after = settled[-1]
    operator.put(keys.runtime_request, small)
    stack.session("build-gradient").put(keys.stimulus("gradient"), bytes(8 * MB),
                                        congestion_control=RELIABLE_DELIVERY)
    wait_until(lambda: len(heard) == 2 and fields, 20, what="the small request and the field")
    print(f"\n{puts} puts of 60 MB on the request key: runtime {before:.0f} -> {after:.0f} MiB")
    assert puts >= 2
    assert heard == [len(small)] * 2  # not one of the 60 MB puts delivered
    assert fields == [8 * MB]  # a big key keeps its size
    assert after - before < 20, (before, after)
    assert stack.processes.started[0][1].poll() is None
