"""Per-role rate limits on the queries the runtime answers (its tree).

Zenoh's downsampling at the router limits per link, and it dropped a legitimate query that
came soon after another of the same session (a reply-gate refresh, then a tree query); a
query names no sender either. So each role asks on a lane of its own, ``.../runtime/tree/
<role>``, which the router's ACL lets that role alone query (jde_runtime/security/acl.py), and the
runtime gives every lane (and the common ``.../runtime/tree`` of the plain stack and older
tools) a token bucket: ``rate`` queries a second, bursts of ``rate``. A query over its lane's
budget is dropped at once, unanswered and unbuilt, so a role flooding the tree (13.6-16.9 k
queries in 5 s from one observer) spends its own lane only: every schema's and the
operator's are answered as before.
"""

from __future__ import annotations

import threading
import time


class QueryBudget:
    """Token buckets by lane; thread-safe (Zenoh's callback threads ask)."""

    def __init__(self, rate: float) -> None:
        self._rate = rate
        self._lock = threading.Lock()
        self._buckets: dict[str, tuple[float, float]] = {}  # lane → (tokens, at monotonic)
        self.refused: dict[str, int] = {}  # lane → queries dropped so far

    def admit(self, lane: str) -> bool:
        """Whether a query on ``lane`` is answered (False: over its budget, drop it)."""
        now = time.monotonic()
        with self._lock:
            tokens, at = self._buckets.get(lane, (self._rate, now))
            tokens = min(self._rate, tokens + (now - at) * self._rate)
            if tokens < 1.0:
                self._buckets[lane] = (tokens, now)
                self.refused[lane] = self.refused.get(lane, 0) + 1
                return False
            self._buckets[lane] = (tokens - 1.0, now)
            return True
