"""Process plumbing shared by every jde-nav program: logging, one-line start-up errors and
clean shutdown on signals."""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import threading
from collections.abc import Iterator


def setup_logging(name: str, verbose: bool = False) -> logging.Logger:
    """Log lines ``time level name: message`` on stderr; level from ``JDE_LOG`` or ``-v``."""
    level = logging.DEBUG if verbose else os.environ.get("JDE_LOG", "INFO").upper()
    logging.basicConfig(level=level, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    return logging.getLogger(name)


@contextlib.contextmanager
def startup_errors(prog: str) -> Iterator[None]:
    """While a process reads its settings and opens its session: bad input (ValueError) or no
    router (ConnectionError) ends it with one line ``prog: error`` on stderr and exit status
    2, never a traceback."""
    try:
        yield
    except (ValueError, ConnectionError) as error:
        print(f"{prog}: {error}", file=sys.stderr)
        raise SystemExit(2) from None


def yield_cpu(nice: int) -> None:
    """Add ``nice`` to the niceness of every thread of this process (Linux keeps one per
    thread): those already running (a BLAS pool started at import) and, since a new thread
    inherits its creator's, Zenoh's threads started afterwards. Raising it needs no
    privilege; the kernel caps it at 19."""
    if nice <= 0:
        return
    try:
        threads = [int(task) for task in os.listdir("/proc/self/task")]
    except OSError:  # no /proc: the calling thread only
        os.nice(nice)
        return
    for thread in threads:
        with contextlib.suppress(OSError):  # a thread that just ended
            os.setpriority(os.PRIO_PROCESS, thread,
                           min(19, os.getpriority(os.PRIO_PROCESS, thread) + nice))


def stop_on_signals() -> threading.Event:
    """An event set by SIGINT or SIGTERM, so main loops end normally and close their sessions.

    Zenoh joins its threads before ``atexit`` runs, so a process must leave its main loop
    and close its session itself; raising from a signal handler inside a Zenoh call is not
    safe, hence the event.
    """
    stop = threading.Event()

    def handle(signum: int, _frame: object) -> None:
        logging.getLogger("jde").info("received %s, shutting down", signal.Signals(signum).name)
        stop.set()

    signal.signal(signal.SIGINT, handle)
    signal.signal(signal.SIGTERM, handle)
    return stop
