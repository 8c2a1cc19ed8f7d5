"""How an evaluation ends and shows its progress: exit statuses, the failures that end it early
and the progress bar (shared by the evaluation, its worker pool and its Dask cluster)."""

from __future__ import annotations

import sys
import threading
import time
from typing import Any

EXIT_OK, EXIT_STACK, EXIT_USAGE = 0, 1, 2
EXIT_INTERRUPTED = 130  # as a shell reports a Ctrl-C


class WorldLost(RuntimeError):
    """The simulator restarted during a scenario: the scenario's world is gone."""


class StackFailed(RuntimeError):
    """The stack broke during the evaluation (a process died, nothing answers)."""


class Interrupted(StackFailed):
    """Ctrl-C or SIGTERM during the evaluation."""


class ProgressBar:
    """A one-line progress bar on stderr (a line per scenario when not a terminal)."""

    WIDTH = 24

    def __init__(self, total: int, stream=sys.stderr,  # noqa: ANN001 - text stream
                 live: bool = True) -> None:
        self.total = total
        self.stream = stream
        self.tty = stream.isatty()
        self.live = live  # one stack: the running scenario's progress too
        self.last = 0.0
        self.done = 0
        self._lock = threading.Lock()

    def update(self, done: int, name: str, detail: str) -> None:
        if not self.tty or not self.live:
            return
        now = time.monotonic()
        if now - self.last < 0.2:
            return
        self.last = now
        filled = round(self.WIDTH * done / self.total)
        bar = "#" * filled + "-" * (self.WIDTH - filled)
        self.stream.write(f"\r[{bar}] {done}/{self.total} {name}: {detail}\x1b[K")
        self.stream.flush()

    def finished(self, record: dict[str, Any]) -> None:
        outcome = "reached" if record["reached"] else f"NOT reached ({record['reason']})"
        with self._lock:
            self.done += 1
            line = (f"[{self.done}/{self.total}] {record['name']}: {outcome} in "
                    f"{record['time_s']:.1f} s, {record['path_length_m']:.1f} m, "
                    f"{record['collisions']} collision(s), score {record['score']:.3f}")
            self.stream.write(("\r" + line + "\x1b[K\n") if self.tty else line + "\n")
            self.stream.flush()
