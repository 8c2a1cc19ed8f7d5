"""Writing lines to the user's terminal (or pipe) without ever letting it stall the stack.

The supervisor relays every child's output; if it wrote straight to its stdout, a closed
stdout (``jde up | head``, a terminal that went away) would kill the relay with BrokenPipeError
and a full one (a paused terminal, a pipe nobody reads, EAGAIN on a non-blocking descriptor)
would block it — and a child whose output is not read blocks on its next log line. So lines go
into a bounded queue that one writer thread drains: callers never wait, a full queue drops
lines (counted, and said so once the output moves again), a closed output is given up for good.
The children's log files are written by the callers themselves, so they keep everything.
"""

from __future__ import annotations

import contextlib
import os
import queue
import threading
import time
from typing import IO

CAPACITY = 10_000  # lines waiting for a slow output before new ones are dropped
RETRY_S = 0.05  # s between attempts while the output is full (EAGAIN)


class LineSink:
    """A text stream fed from any thread, never blocking the caller."""

    def __init__(self, stream: IO[str], capacity: int = CAPACITY) -> None:
        self.stream = stream
        self.broken = False  # the output is closed: nothing more is written to it
        self.dropped = 0  # lines lost because the output did not keep up
        self._queue: queue.Queue[str | None] = queue.Queue(maxsize=capacity)
        self._lock = threading.Lock()
        self._reported = 0
        self._thread = threading.Thread(target=self._drain, name="output-writer", daemon=True)
        self._thread.start()

    def write(self, line: str) -> None:
        """Queue ``line`` (with its newline) for the output; drop it if the queue is full."""
        if self.broken:
            return
        try:
            self._queue.put_nowait(line)
        except queue.Full:
            with self._lock:
                self.dropped += 1

    def flush(self, timeout: float = 2.0) -> bool:
        """Wait up to ``timeout`` s until every queued line was handed to the output."""
        deadline = time.monotonic() + timeout
        while self._queue.unfinished_tasks and not self.broken:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.01)
        return True

    def close(self, timeout: float = 2.0) -> None:
        """Flush (up to ``timeout`` s); a closed output's descriptor is pointed at /dev/null,
        so the interpreter's own flush at exit does not fail on it."""
        self.flush(timeout)
        if self.broken:
            with contextlib.suppress(OSError, ValueError, AttributeError):
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, self.stream.fileno())
                os.close(devnull)

    def _drain(self) -> None:
        while True:
            line = self._queue.get()
            try:
                if line is not None and not self.broken:
                    self._emit(line)
            finally:
                self._queue.task_done()

    def _emit(self, line: str) -> None:
        with self._lock:
            lost = self.dropped - self._reported
            self._reported = self.dropped
        if lost:
            line = f"[{lost} line(s) of output dropped: the output did not keep up]\n" + line
        while not self.broken:
            try:
                self.stream.write(line)
                line = ""
                self.stream.flush()
                return
            except BlockingIOError:
                # EAGAIN: whatever the stream buffered goes out with the next flush.
                line = ""
                time.sleep(RETRY_S)
            except (BrokenPipeError, ValueError, OSError):
                # Closed (EPIPE, or the file object itself closed): give the output up.
                self.broken = True
                while True:  # let waiting callers and flush() go on at once
                    try:
                        self._queue.get_nowait()
                    except queue.Empty:
                        return
                    self._queue.task_done()
