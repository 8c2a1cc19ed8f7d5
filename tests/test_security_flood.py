"""200 MB puts on a key their sender may use are dropped by the router's message size limit,
while the motor channel (runtime → router → simulator) keeps its latency, measured against a
baseline taken in the same run (the puts follow each other for the whole measurement)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Iterator

import pytest
import zenoh

from jde_runtime.security.acl import MAX_MESSAGE_BYTES
from jde_runtime.transport.zenoh_session import RELIABLE_DELIVERY
from jde_runtime.wire.runtime_messages import MotorCommand
from tests.conftest import wait_until
from tests.secure_stack import SecureStack

PINGS = 200
PING_PERIOD_S = 0.01
MB = 1024 * 1024


@pytest.fixture
def stack(tmp_path) -> Iterator[SecureStack]:
    secure = SecureStack(tmp_path)
    try:
        secure.start_runtime()
        yield secure
    finally:
        secure.close()


class MotorProbe:
    """One-way latency of MotorCommands from a runtime-role session to a sim-role one."""

    def __init__(self, stack: SecureStack) -> None:
        key = stack.keys.motors
        self._sent: dict[int, float] = {}
        self.latencies: dict[int, float] = {}
        stack.session("sim").declare_subscriber(key, self._receive)
        self._publisher = stack.session("runtime").declare_publisher(
            key, congestion_control=RELIABLE_DELIVERY, express=True)
        self._seq = 1

    def _receive(self, sample: zenoh.Sample) -> None:
        seq = MotorCommand.decode(sample.payload.to_bytes()).seq
        self.latencies[seq] = time.perf_counter() - self._sent[seq]

    def run(self, count: int) -> list[int]:
        seqs = list(range(self._seq, self._seq + count))
        self._seq += count
        for seq in seqs:
            self._sent[seq] = time.perf_counter()
            self._publisher.put(MotorCommand(v=0.0, w=0.0, seq=seq).encode())
            time.sleep(PING_PERIOD_S)
        wait_until(lambda: all(seq in self.latencies for seq in seqs), 10,
                   what=f"{count} motor commands delivered")
        return seqs

    def figures(self, seqs: list[int]) -> tuple[float, float]:
        values = sorted(1000 * self.latencies[seq] for seq in seqs)
        return statistics.median(values), values[int(0.99 * (len(values) - 1))]


def test_200_mb_put_is_dropped_and_motors_keep_their_latency(stack: SecureStack):
    keys = stack.keys
    delivered: list[int] = []
    stack.session("navigation").declare_subscriber(
        keys.stimulus("gradient"), lambda s: delivered.append(len(s.payload.to_bytes())))
    probe = MotorProbe(stack)
    probe.run(20)  # warm-up: declarations propagated, first-message costs paid

    baseline = probe.figures(probe.run(PINGS))
    # The attacker is its own process holding Build-Gradient's credentials (it may publish
    # the field: only the size stops it), putting 200 MB after 200 MB for the whole window.
    flood = stack.start("flood", "harness.flood", keys.stimulus("gradient"), "200",
                        str(PINGS * PING_PERIOD_S + 1.0), role="build-gradient")
    wait_until(lambda: "flooding" in stack.log("flood"), 30, what="the flood started")
    time.sleep(0.2)
    during = probe.figures(probe.run(PINGS))
    assert flood.wait(60) == 0
    puts = stack.log("flood").split("puts ")[1].split()
    count, mean_s = int(puts[0]), float(puts[2])
    assert count >= 2

    attacker = stack.session("build-gradient")
    attacker.put(keys.stimulus("gradient"), bytes(40 * MB),
                 congestion_control=RELIABLE_DELIVERY)  # under the limit: delivered
    wait_until(lambda: delivered, 20, what="the 40 MB field delivered after the flood")
    time.sleep(0.5)
    assert delivered == [40 * MB] and MAX_MESSAGE_BYTES < 200 * MB
    print(f"\nmotor latency ms, baseline p50 {baseline[0]:.2f} p99 {baseline[1]:.2f}; during "
          f"the 200 MB put p50 {during[0]:.2f} p99 {during[1]:.2f} (p50 ×"
          f"{during[0] / baseline[0]:.2f}, p99 ×{during[1] / baseline[1]:.2f}); {count} puts of "
          f"200 MB back to back from another process, {mean_s:.2f} s each")
    # Loose on purpose (a shared 2-core machine): a flood that stalled the router for the
    # length of its transfer would put hundreds of milliseconds here.
    assert during[0] < 10 * baseline[0] + 5.0
    assert stack.processes.started[0][1].poll() is None  # the router host survived
