"""One Zenoh subscriber for many keys, so samples are handled in the order they arrived.

zenoh-python runs the callbacks of each subscriber on a thread of its own: two samples a
sender published one after the other on two keys may be handled in either order by two
subscribers of the receiving session (measured here: hundreds of inversions in 2000 samples).
Through one subscriber on a key expression covering both they are handled in arrival order,
which for one sender is its publication order, and the router keeps causality (a sample that
caused another one arrives first). Lockstep relies on that: a schema must see the sensor data
of an instant before the order to iterate at it, the runtime a schema's report before its
motor command.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import TypeVar

import zenoh

from jde_runtime.wire import DropCounter, Message, decode_or_drop

Handler = Callable[[zenoh.Sample], None]
M = TypeVar("M", bound=Message)
log = logging.getLogger("jde.dispatch")


def decode_sample(message_type: type[M], sample: zenoh.Sample, drops: DropCounter) -> M | None:
    """The sample's payload as ``message_type``; None, counted in ``drops`` under the sample's
    key, when it does not decode."""
    return decode_or_drop(message_type, sample.payload.to_bytes(), str(sample.key_expr), drops)


class Dispatcher:
    """Callable as a subscriber's callback: hands each sample to the handlers of its key (an
    exact key, or a key expression with wildcards). Handlers may be added at any time."""

    def __init__(self) -> None:
        self._exact: dict[str, tuple[Handler, ...]] = {}
        self._patterns: tuple[tuple[zenoh.KeyExpr, Handler], ...] = ()

    def add(self, key: str, handler: Handler) -> None:
        if "*" in key or "$" in key:
            self._patterns = (*self._patterns, (zenoh.KeyExpr(key), handler))
        else:
            self._exact = {**self._exact, key: (*self._exact.get(key, ()), handler)}

    def __call__(self, sample: zenoh.Sample) -> None:
        handlers = self._exact.get(str(sample.key_expr), ())
        if self._patterns:
            handlers = (*handlers, *(handler for pattern, handler in self._patterns
                                     if pattern.intersects(sample.key_expr)))
        for handler in handlers:
            try:
                handler(sample)
            except Exception:  # one handler's bug must not starve the others
                log.exception("handler of %s failed", sample.key_expr)
