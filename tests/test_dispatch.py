"""The Dispatcher's promise, over a real router: samples a sender published one after the other
on several keys reach the handlers in that order (lockstep's determinism rests on it), and
each handler hears its own key only."""

from __future__ import annotations

import contextlib
import threading

import zenoh

from jde_runtime.transport.dispatch import Dispatcher
from jde_runtime.transport.zenoh_session import ZenohSettings, make_config
from tests.conftest import wait_until

SAMPLES = 3000
KEYS = ("order/a", "order/b", "order/c/deep")


def test_samples_on_several_keys_arrive_in_publication_order(router_endpoint):
    heard: list[tuple[str, int]] = []
    lock = threading.Lock()

    def on(key: str):
        def handler(sample: zenoh.Sample) -> None:
            with lock:
                heard.append((key, int(sample.payload.to_bytes())))
        return handler

    settings = ZenohSettings(router=router_endpoint)
    with zenoh.open(make_config(settings)) as sender, \
            zenoh.open(make_config(settings)) as receiver, contextlib.ExitStack() as kept:
        inputs = Dispatcher(receiver, kept.enter_context)
        for key in KEYS[:2]:
            inputs.add(key, on(key))
        inputs.add("order/c/*", on("order/c/*"))  # a key expression, as the runtime uses
        # BLOCK: a loaded machine must not shed any of them (the default drops when queues fill).
        publishers = [sender.declare_publisher(key,
                                               congestion_control=zenoh.CongestionControl.BLOCK)
                      for key in KEYS]
        probe = sender.declare_publisher("order/probe")
        probe_heard = threading.Event()
        kept.enter_context(receiver.declare_subscriber("order/probe",
                                                       lambda _: probe_heard.set()))
        wait_until(lambda: probe.put(b"0") or probe_heard.is_set(), 5.0,
                   what="the receiver's subscriptions at the router")
        for seq in range(SAMPLES):
            publishers[seq % len(KEYS)].put(str(seq).encode())
        wait_until(lambda: len(heard) >= SAMPLES, 10.0, what=f"{SAMPLES} samples")
    assert [seq for _, seq in heard] == list(range(SAMPLES))
    expected = {0: "order/a", 1: "order/b", 2: "order/c/*"}
    assert all(key == expected[seq % len(KEYS)] for key, seq in heard)
