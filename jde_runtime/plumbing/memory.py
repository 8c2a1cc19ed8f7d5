"""Memory handed back to the system after a burst of large messages.

The router reassembles a message up to the link's limit (64 MiB, for the largest field)
before its per-key size filter can drop it; glibc's allocator then keeps the freed pages: 60 MB
puts on a small key grew the runtime that hosts the router by ~90 MiB for good. ``malloc_trim``
returns the free pages at the top of every arena; the runtime calls it every few seconds (a
few milliseconds at most, on its worker, never on the motor path).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import time

TRIM_EVERY_S = 2.0  # s wall

_name = ctypes.util.find_library("c")
_trim = getattr(ctypes.CDLL(_name), "malloc_trim", None) if _name else None  # glibc only


class Trimmer:
    """Calls ``malloc_trim(0)`` at most every :data:`TRIM_EVERY_S` (nothing without glibc)."""

    def __init__(self) -> None:
        self._next = 0.0

    def maybe(self) -> None:
        now = time.monotonic()
        if _trim is not None and now >= self._next:
            self._next = now + TRIM_EVERY_S
            _trim(0)
