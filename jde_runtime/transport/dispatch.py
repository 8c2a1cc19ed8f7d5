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
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

import zenoh

from jde_runtime.wire.codec import DropCounter, Message, decode_or_drop

Handler = Callable[[zenoh.Sample], None]
# What a sample lets through, in order: e.g. itself; nothing (held or refused); or the samples
# a clock vouches for, then the clock (a schema's sensor gate).
Admit = Callable[[str, zenoh.Sample], Iterable[tuple[str, zenoh.Sample]]]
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
        # Asked once per sample before any handler (a schema's sensor signatures).
        self._admit = admit
        self._handlers: dict[str, tuple[Handler, ...]] = {}

    def add(self, key: str, handler: Handler) -> None:
        known = key in self._handlers
        self._handlers[key] = (*self._handlers.get(key, ()), handler)
        if not known:
            self._keep(self._session.declare_subscriber(key, zenoh.handlers.Callback(
                functools.partial(self._deliver, key), indirect=False)))

    def _deliver(self, key: str, sample: zenoh.Sample) -> None:
        if self._admit is None:
            self._handle(key, sample)
            return
        for admitted_key, admitted in self._admit(key, sample):
            self._handle(admitted_key, admitted)

    def _handle(self, key: str, sample: zenoh.Sample) -> None:
        for handler in self._handlers[key]:
            try:
                handler(sample)
            except Exception:  # one handler's bug must not starve the others
                log.exception("handler of %s failed", sample.key_expr)
