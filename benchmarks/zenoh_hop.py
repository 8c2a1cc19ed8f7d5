"""A bare Zenoh hop, client → router → client, measured through a given router in this
process (one clock at both ends): the baseline the stack's latencies are compared with, in
the same run. 1.5 kB payloads, express, BLOCK, one at a time (the next after the previous
one arrived), as a scan or a command travels."""

from __future__ import annotations

import threading
import time

import numpy as np
import zenoh

from jde_runtime.zenoh_session import ZenohSettings, make_config

KEY = "bench/hop"


def bare_hop(router: str, samples: int = 1000, size: int = 1500,
             timeout_s: float = 2.0) -> np.ndarray:
    """One-way latencies (ms) of ``samples`` puts through ``router``."""
    arrived = threading.Event()
    stamps: list[float] = []
    payload = bytes(size)
    config = make_config(ZenohSettings(router=router))
    with zenoh.open(config) as sender, zenoh.open(make_config(ZenohSettings(router=router))) \
            as receiver:
        def receive(_sample: zenoh.Sample) -> None:
            stamps.append(time.perf_counter())
            arrived.set()

        subscriber = receiver.declare_subscriber(KEY, receive)
        publisher = sender.declare_publisher(KEY, congestion_control=zenoh.CongestionControl.BLOCK,
                                             express=True)
        time.sleep(0.3)  # the subscription reaches the router
        latencies = []
        for _ in range(samples + 20):  # the first ones warm the path up
            arrived.clear()
            began = time.perf_counter()
            publisher.put(payload)
            if arrived.wait(timeout_s):
                latencies.append((stamps[-1] - began) * 1000.0)
            time.sleep(0.001)
        publisher.undeclare()
        subscriber.undeclare()
    return np.array(latencies[20:])
