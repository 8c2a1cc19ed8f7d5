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
    for thread in _threads():
        with contextlib.suppress(OSError):  # a thread that just ended
            os.setpriority(os.PRIO_PROCESS, thread,
                           min(19, os.getpriority(os.PRIO_PROCESS, thread) + nice))


def _threads() -> list[int]:
    """Every thread of this process (the calling one only without /proc)."""
    try:
        return [int(task) for task in os.listdir("/proc/self/task")]
    except OSError:
        return [0]


_refusal_said = threading.Event()


def set_realtime(priority: int, log: logging.Logger) -> bool:
    """Schedule every thread of this process first-in first-out at real-time ``priority``
    (1..99), or back under the normal time-sharing policy (0, its niceness kept); threads
    started afterwards inherit it from their creator.

    Why: at a laser instant every process of the stack wakes on two cores, and a message on
    the motor path waits behind the others' work at each of its ~ten thread wake-ups
    (niceness only weighs the shares, it does not preempt). A real-time thread runs as soon
    as it wakes. The processes given a priority use ~1-3 % of a core each, and the kernel
    keeps 5 % of every second for the others whatever a real-time thread does
    (sched_rt_runtime_us). Raising the policy needs CAP_SYS_NICE (root) or an rtprio limit
    (``ulimit -r``; Compose's opt-in ``compose.rt.yaml``); without it the process says so
    once and runs at the normal priority. Returns whether every thread took the policy."""
    policy = os.SCHED_FIFO if priority > 0 else os.SCHED_OTHER
    try:
        param = os.sched_param(priority)
    except AttributeError:  # no sched_* calls on this platform
        return False
    for thread in _threads():
        try:
            os.sched_setscheduler(thread, policy, param)
        except ProcessLookupError:  # a thread that just ended
            continue
        except OSError as error:
            if not _refusal_said.is_set():  # once: a driver asks at every turn in control
                _refusal_said.set()
                log.warning("real-time priority %d refused (%s: needs CAP_SYS_NICE or an "
                            "rtprio limit, e.g. ulimit -r 99): running at the normal priority",
                            priority, error.strerror)
            return False
    return True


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
