"""Subscriptions whose samples are handled in the order they arrived, on the session's network
thread.

zenoh-python runs a callback on a thread of its own per subscriber unless told otherwise
(``Callback(indirect=True)``, the default): two samples a sender published one after the
other on two keys may then be handled in either order by two subscribers of the receiving
session (measured here: 7 inversions in 2000 samples), and every sample pays a thread switch.
A direct callback (``indirect=False``) runs on the thread that read the sample from the link,
so the handlers of all the keys of one session see the samples in arrival order (0 inversions
in the same measure), which for one sender is its publication order, and the router keeps
causality (a sample that caused another one arrives first). Lockstep relies on that: a schema
must see the sensor data of an instant before the order to iterate at it, the runtime a
schema's report, requests and motor command before its IterationDone. Each process
subscribes to its own keys only, so no process decodes, or even receives, what it does not
use.

A direct handler holds that network thread: it decodes and queues, and never waits (no
query, no blocking put).

A handler may come in two steps (:meth:`Dispatcher.add_prepared`): ``prepare(sample)`` as the
sample arrives, which decodes it and changes nothing else, and the delivery it returns, run
once the sample is admitted. A schema's sensor gate (jde_runtime/security/sensor_gate.py)
holds each laser scan and pose until the clock after it is verified; decoded as they arrive,
they no longer wait until that verification to be decoded one after the other, on the path of
the iteration that waits for them (measured in the secure stack: 0.19 ms of VFF's scan →
command). Unverified data go through the checked codec only, as every message does before its
MAC is checked (the runtime's motor commands), and no handler sees them before they are
admitted.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

import zenoh

from jde_runtime.wire.codec import DropCounter, Message, decode_or_drop

Handler = Callable[[zenoh.Sample], None]
Delivery = Callable[[], None]
# A handler's first step, as the sample arrives: its delivery (None: nothing to deliver).
Prepare = Callable[[zenoh.Sample], Delivery | None]
Prepared = tuple[zenoh.Sample, tuple[Delivery | None, ...]]  # a sample and its deliveries
# What a sample lets through, in order, each with what came with it (here, its deliveries):
# e.g. itself; nothing (held or refused); or the samples a clock vouches for, then the clock
# (a schema's sensor gate).
Admit = Callable[[str, zenoh.Sample, Prepared], Iterable[Prepared]]
M = TypeVar("M", bound=Message)
log = logging.getLogger("jde.dispatch")


def decode_sample(message_type: type[M], sample: zenoh.Sample, drops: DropCounter) -> M | None:
    """The sample's payload as ``message_type``; None, counted in ``drops`` under the sample's
    key, when it does not decode."""
    return decode_or_drop(message_type, sample.payload.to_bytes(), str(sample.key_expr), drops)


class Dispatcher:
    """Subscribes a session to each key (or key expression) given to :meth:`add`, with direct
    callbacks: each sample goes to the handlers of the key it came through, in arrival order
    across all the keys. Handlers may be added at any time; ``keep`` holds each declared
    subscriber until the owner's end (e.g. an ``ExitStack``'s ``enter_context``)."""

    def __init__(self, session: zenoh.Session, keep: Callable[[Any], Any],
                 admit: Admit | None = None) -> None:
        self._session = session
        self._keep = keep
        # Asked once per sample before any delivery (a schema's sensor signatures).
        self._admit = admit
        self._handlers: dict[str, tuple[Prepare, ...]] = {}

    def add(self, key: str, handler: Handler) -> None:
        """``handler(sample)`` for each admitted sample of ``key``."""
        self.add_prepared(key, functools.partial(_whole, handler))

    def add_prepared(self, key: str, prepare: Prepare) -> None:
        """``prepare(sample)`` as each sample of ``key`` arrives; the delivery it returns once
        the sample is admitted."""
        known = key in self._handlers
        self._handlers[key] = (*self._handlers.get(key, ()), prepare)
        if not known:
            self._keep(self._session.declare_subscriber(key, zenoh.handlers.Callback(
                functools.partial(self._deliver, key), indirect=False)))

    def _deliver(self, key: str, sample: zenoh.Sample) -> None:
        prepared = (sample, tuple(_guarded(prepare, sample) for prepare in self._handlers[key]))
        if self._admit is None:
            _run(prepared)
            return
        for admitted in self._admit(key, sample, prepared):
            _run(admitted)


def _whole(handler: Handler, sample: zenoh.Sample) -> Delivery:
    return functools.partial(handler, sample)


def _guarded(prepare: Prepare, sample: zenoh.Sample) -> Delivery | None:
    try:
        return prepare(sample)
    except Exception:  # one handler's bug must not starve the others
        log.exception("handler of %s failed", sample.key_expr)
        return None


def _run(prepared: Prepared) -> None:
    sample, deliveries = prepared
    for delivery in deliveries:
        if delivery is None:
            continue
        try:
            delivery()
        except Exception:  # one handler's bug must not starve the others
            log.exception("handler of %s failed", sample.key_expr)
