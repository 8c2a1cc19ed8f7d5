"""A bare Zenoh hop, client → router → client, measured through a given router (one clock at
both ends): the baseline the stack's latencies are compared with, in the same run. 1.5 kB
payloads, express, BLOCK, one at a time (the next after the previous one arrived), as a scan
or a command travels.

How often the puts go matters on these machines: a thread that slept runs its first lines
several times slower (measured here: a LaserScan decode 25 µs back to back, 310 µs after a
10 ms sleep, 480 µs after 100 ms; a bare hop p50 0.37 ms 1 ms apart, 1.06 ms 100 ms apart).
A scan travels once per laser period, so the baseline of the scan → command path is a hop at
that cadence, while the stack runs (:func:`hop_alongside`); the hop 1 ms apart is the
machine's best case, printed too.

    python benchmarks/zenoh_hop.py ROUTER [--samples N] [--gap S] [--realtime P] [--secrets DIR]
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import zenoh

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from jde_runtime.plumbing.process import set_realtime
from jde_runtime.security.acl import OBSERVER, SIM
from jde_runtime.security.credentials import role_environment
from jde_runtime.transport.zenoh_session import ZenohSettings, make_config
from jde_runtime.wire.keys import Keys

KEY = "bench/hop"
SECURE_HOP_ROBOT = "hop-bench"  # the ACL lets the simulator's role put its stats, any robot's


def bare_hop(router: str, samples: int = 1000, size: int = 1500,
             timeout_s: float = 2.0, gap_s: float = 0.001,
             secrets: Path | None = None) -> np.ndarray:
    """One-way latencies (ms) of ``samples`` puts through ``router``, ``gap_s`` apart; with
    ``secrets`` (a secure stack's router: authenticated, with the ACL) the sender is the
    simulator's role and the receiver the observer's, on a key of a robot nobody runs."""
    arrived = threading.Event()
    stamps: list[float] = []
    payload = bytes(size)
    key = Keys(SECURE_HOP_ROBOT).sim_stats if secrets is not None else KEY
    with zenoh.open(make_config(_as(router, secrets, SIM))) as sender, \
            zenoh.open(make_config(_as(router, secrets, OBSERVER))) as receiver:
        def receive(_sample: zenoh.Sample) -> None:
            stamps.append(time.perf_counter())
            arrived.set()

        subscriber = receiver.declare_subscriber(key, receive)
        publisher = sender.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK,
                                             express=True)
        time.sleep(0.3)  # the subscription reaches the router
        latencies = []
        for _ in range(samples + 20):  # the first ones warm the path up
            arrived.clear()
            began = time.perf_counter()
            publisher.put(payload)
            if arrived.wait(timeout_s):
                latencies.append((stamps[-1] - began) * 1000.0)
            time.sleep(gap_s)
        publisher.undeclare()
        subscriber.undeclare()
    return np.array(latencies[20:])


def _as(router: str, secrets: Path | None, role: str) -> ZenohSettings:
    if secrets is None:
        return ZenohSettings(router=router)
    env = role_environment(secrets, role)
    return ZenohSettings(router=router, user=env["JDE_ZENOH_USER"],
                         password=env["JDE_ZENOH_PASSWORD"])


@contextlib.contextmanager
def hop_alongside(router: str, samples: int, gap_s: float, realtime: int,
                  secrets: Path | None = None) -> Iterator[list[np.ndarray]]:
    """A bare hop measured in a process of its own (at real-time priority ``realtime``, 0 =
    normal) while the caller's block runs; its latencies (ms) are in the yielded list once
    the block is left (waiting for the rest of the samples)."""
    command = [sys.executable, __file__, router, "--samples", str(samples), "--gap", str(gap_s),
               "--realtime", str(realtime)] + (["--secrets", str(secrets)] if secrets else [])
    result: list[np.ndarray] = []
    with subprocess.Popen(command, stdout=subprocess.PIPE, text=True) as process:
        try:
            yield result
            out, _ = process.communicate(timeout=samples * (gap_s + 0.1) + 60.0)
        finally:
            process.kill()
    result.append(np.array([float(line) for line in out.split()]))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Bare Zenoh hops through ROUTER; prints each "
                                                 "one-way latency (ms), one per line.")
    parser.add_argument("router", help="router endpoint, e.g. tcp/127.0.0.1:7447")
    parser.add_argument("--samples", type=int, default=1000, help="puts (default %(default)s)")
    parser.add_argument("--gap", type=float, default=0.001, metavar="S",
                        help="s between a put's arrival and the next put (default %(default)s)")
    parser.add_argument("--realtime", type=int, default=0, metavar="P",
                        help="SCHED_FIFO priority of this process (default 0 = normal)")
    parser.add_argument("--secrets", type=Path, metavar="DIR",
                        help="a secure stack's `jde secrets` directory: hop as its roles")
    args = parser.parse_args(argv)
    set_realtime(args.realtime, logging.getLogger("zenoh_hop"))
    for latency in bare_hop(args.router, args.samples, gap_s=args.gap, secrets=args.secrets):
        print(f"{latency:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
