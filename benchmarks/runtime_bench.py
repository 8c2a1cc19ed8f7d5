"""Runtime action-selection latency and parent-arbitration round trip.

Starts a router (in this process), the runtime and three toy schema processes: a parent whose
arbitration prefers child ``a``, a child ``a`` whose preconditions flip every few iterations,
and a child ``b`` that is always READY. Every flip of ``a`` is a transition: ``a`` READY →
two READY siblings → the parent arbitrates → ``a`` ACTIVE; ``a`` not READY → ``b`` ACTIVE.
Measured: from the report in which ``a``'s preconditions changed (its wall time) to the
reception of the published ACTIVE state of the new winner; and the round trip of an
arbitration request to the parent's process. Target: p99 ≤ 5 ms.

    python benchmarks/runtime_bench.py [--transitions 1000]
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import zenoh

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.zenoh_hop import bare_hop
from jde_runtime.transport.zenoh_session import ZenohSettings, open_session
from jde_runtime.wire.keys import OPERATOR, Keys
from jde_runtime.wire.runtime_messages import (
    ActivationRequest,
    ArbitrationRequest,
    IterationReport,
    StateChange,
    TreeReply,
)


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def percentiles(samples: list[float]) -> str:
    ms = np.array(samples) * 1000.0
    return (f"n={len(ms)}  p50={np.percentile(ms, 50):.2f} ms  p90={np.percentile(ms, 90):.2f} ms"
            f"  p99={np.percentile(ms, 99):.2f} ms  max={ms.max():.2f} ms")


class TransitionClock:
    """Pairs each precondition flip of ``a`` with the ACTIVE state it causes."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.previous: bool | None = None
        self.pending: tuple[float, str] | None = None  # (flip wall time, expected winner)
        self.latencies: dict[str, list[float]] = {"a": [], "b": []}
        self.missed = 0

    def on_report(self, sample: zenoh.Sample) -> None:
        report = IterationReport.decode(sample.payload.to_bytes())
        with self.lock:
            if report.state != "SLEPT" and self.previous is not None and \
                    report.preconditions != self.previous:
                if self.pending is not None:
                    self.missed += 1
                self.pending = (report.wall_time, "a" if report.preconditions else "b")
            self.previous = report.preconditions

    def on_state(self, sample: zenoh.Sample) -> None:
        now = time.time()
        change = StateChange.decode(sample.payload.to_bytes())
        with self.lock:
            if change.state == "ACTIVE" and self.pending and change.name == self.pending[1]:
                self.latencies[change.name].append(now - self.pending[0])
                self.pending = None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--transitions", type=int, default=1000)
    parser.add_argument("--round-trips", type=int, default=1000)
    args = parser.parse_args()

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    keys = Keys("bench")
    env = dict(os.environ, JDE_ROUTER=endpoint, JDE_ROBOT=keys.robot, PYTHONPATH=str(REPO),
               JDE_LOG="WARNING")
    workdir = Path(tempfile.mkdtemp(prefix="jde-bench-"))
    (workdir / "b.ready").touch()
    schema = [sys.executable, "-m", "jde_runtime.transport.schema_cli"]
    commands = [
        # hosts the router, as `jde up` does
        [sys.executable, "-m", "jde_runtime.transport.runtime_service"],
        [*schema, "parent", "--class", "harness.toy_schemas:ToyParent", "--clock", "wall",
         "--param", "period=0.05", "--param", "children=a,b", "--param", "priority=a,b"],
        [*schema, "a", "--class", "harness.toy_schemas:ToggleChild", "--clock", "wall",
         "--param", "period=0.01", "--param", "toggle_every=3"],
        [*schema, "b", "--class", "harness.toy_schemas:ToyChild", "--clock", "wall",
         "--param", "period=0.01", "--param", f"ready_file={workdir / 'b.ready'}"],
    ]
    children = [subprocess.Popen(command, cwd=REPO, env=env) for command in commands]
    client = open_session(ZenohSettings(router=endpoint), wait_s=30)
    clock = TransitionClock()
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            tree = next((TreeReply.decode(r.ok.payload.to_bytes())
                         for r in client.get(keys.runtime_tree, timeout=1.0) if r.ok), None)
            if tree and {"parent", "a", "b"} <= {s.name for s in tree.schemas}:
                break
            time.sleep(0.2)
        else:
            raise SystemExit("the toy schemas never showed up")
        subscribers = [client.declare_subscriber(keys.schema_report("a"), clock.on_report),
                       client.declare_subscriber(keys.any_state, clock.on_state)]
        client.put(keys.runtime_request, ActivationRequest(
            requester=OPERATOR, target="parent", action="wake").encode())
        deadline = time.monotonic() + 300
        while (sum(map(len, clock.latencies.values())) < args.transitions
               and time.monotonic() < deadline):
            time.sleep(0.1)
        arbitrated, single = list(clock.latencies["a"]), list(clock.latencies["b"])
        latencies = arbitrated + single
        for subscriber in subscribers:
            subscriber.undeclare()

        request = ArbitrationRequest(parent="parent", ready=["b", "a"], awake=["a", "b"]).encode()
        round_trips = []
        for _ in range(args.round_trips):
            started = time.perf_counter()
            replies = list(client.get(keys.schema_arbitrate("parent"), payload=request,
                                      timeout=1.0))
            if any(r.ok for r in replies):
                round_trips.append(time.perf_counter() - started)
        # Through the runtime's router, same conditions: its ends at the normal priority, as
        # the path's are (a toy schema that is not ACTIVE, this process); the router at its own.
        hop = bare_hop(endpoint) / 1000.0  # s
    finally:
        for child in children:
            child.send_signal(signal.SIGTERM)
        for child in children:
            try:
                child.wait(5)
            except subprocess.TimeoutExpired:
                child.kill()
        client.close()

    print(f"machine: {os.cpu_count()} cores")
    print(f"precondition change → published ACTIVE   {percentiles(latencies)}"
          f"  (flips superseded before selection: {clock.missed})")
    print(f"  of which via parent arbitration       {percentiles(arbitrated)}")
    print(f"  of which a single READY sibling       {percentiles(single)}")
    print(f"parent arbitration round trip           {percentiles(round_trips)}")
    print(f"bare Zenoh hop (client → router → client) {percentiles(list(hop))}")
    ratio = np.percentile(latencies, 99) / np.percentile(hop, 99)
    print(f"precondition change → ACTIVE p99 / bare hop p99: ×{ratio:.1f} (target ≤ ×3: "
          f"{'met' if ratio <= 3.0 else 'NOT met'})")
    target_ok = max(np.percentile(latencies, 99), np.percentile(round_trips, 99)) <= 0.005
    print(f"target p99 <= 5 ms: {'met' if target_ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
