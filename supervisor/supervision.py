"""Process supervisor shared by ``jde up`` and ``jde-eval``: the stack as separate processes.

Every child is ``python -m MODULE ...``: forked by the stack's zygote, which imported the
heavy modules once and never opens a Zenoh session, or else spawned (``sys.executable``, never
a fork of a process holding a session; see :mod:`supervisor.forked`); either way the supervisor
is its parent (the subreaper of the zygote's children), it dies with the supervisor and with
nothing else, it shows in ``ps`` as the command that would start it alone, in its own
session / process group so a terminal Ctrl-C reaches only the supervisor, which then stops
the children itself: SIGTERM to each group, a bounded wait,
SIGKILL for stragglers. Each output line is prefixed with the process name (and optionally
copied to ``LOG_DIR/NAME.log``); the last lines of each child are kept so a death can be
reported with its cause. The output never stalls a child: lines reach the terminal through a
:class:`~supervisor.output.LineSink` (a closed or full output loses lines, not processes), and
each child's pipe is drained whatever happens to the terminal or the log file.

Supervision (Erlang style, one-for-one): a child that dies on its own is reported loudly and
restarted after a backoff (RESTART_BACKOFF_S doubling to RESTART_BACKOFF_MAX_S; a child that
ran STABLE_S resets it); after GIVE_UP_DEATHS deaths within GIVE_UP_WINDOW_S the supervisor
gives up on it, loudly.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Protocol

from supervisor.forked import Launcher, Process
from supervisor.output import LineSink
from supervisor.subreaper import AdoptedProcess

REPO = Path(__file__).resolve().parents[1]
TAIL_LINES = 40
STOP_GRACE_S = 5.0  # s, wall: SIGTERM → SIGKILL
RESTART_BACKOFF_S = 0.2  # s, wall: the first restart's delay, doubled at each death ...
RESTART_BACKOFF_MAX_S = 5.0  # ... up to this
STABLE_S = 30.0  # s, wall: a child that lived this long starts again from the first delay
GIVE_UP_DEATHS = 5  # deaths within GIVE_UP_WINDOW_S after which it is not restarted
GIVE_UP_WINDOW_S = 60.0


def stop_processes(started: list[subprocess.Popen[bytes]], grace_s: float = 5.0,
                   sig: signal.Signals = signal.SIGTERM) -> None:
    """``sig`` (SIGTERM; SIGINT for a process that stops its own children on it) to every
    process still running (newest first), then SIGKILL those still there after ``grace_s``:
    nothing started outlives it."""
    for process in reversed(started):
        if process.poll() is None:
            process.send_signal(sig)
    deadline = time.monotonic() + grace_s
    for process in started:
        try:
            process.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(5)


@dataclass(frozen=True)
class ProcessSpec:
    """One child: its label, its module and its arguments."""

    name: str
    module: str
    args: tuple[str, ...] = ()
    env: tuple[tuple[str, str], ...] = ()  # its own environment on top of the common one
    # (credentials: each process runs under its own role, see bringup/secure.py)
    refused_code: int | None = None
    """The exit status by which the child says another process holds its name (maybe an
    impostor): it is restarted without counting a death, the name must come back to ours."""


class Child:
    """A running child process and the tail of its output."""

    def __init__(self, spec: ProcessSpec, process: Process, started: float) -> None:
        self.spec = spec
        self.process = process
        self.tail: deque[str] = deque(maxlen=TAIL_LINES)
        self.reader: threading.Thread | None = None
        self.reported = False
        self.started = started  # s, the supervisor's clock

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def pid(self) -> int:
        return self.process.pid

    def running(self) -> bool:
        return self.process.poll() is None


class Vouchers(Protocol):
    """Who vouches for each launch of a child (the secure stack's one-time tokens,
    jde_runtime/security/vouching.py): the supervisor only says when it launches and when a
    launch has ended."""

    def launch(self, name: str) -> dict[str, str]:
        """The environment entries that tell the child ``name`` its voucher (a path)."""

    def ended(self, name: str) -> None:
        """``name``'s process has ended: its voucher vouches for nobody from now on."""

    def close(self) -> None:
        """The supervisor stops: every voucher ends."""


class Supervisor:
    """Starts the children, relays their output, notices deaths and stops them all.

    ``output``: where prefixed lines go (None = nowhere, e.g. headless ``jde-eval``);
    ``log_dir``: also write each child's raw output to ``NAME.log`` there; ``cwd``: the
    children's working directory (default: ours, so relative paths such as Navigation's
    ``trace_dir`` are the user's); the repository is put on their PYTHONPATH. ``clock``
    times the restarts' backoff, the stable period and the give-up window (a test's own).
    """

    def __init__(self, specs: list[ProcessSpec], *, output: IO[str] | None = sys.stdout,
                 log_dir: Path | None = None, env: dict[str, str] | None = None,
                 cwd: Path | None = None, preload: tuple[str, ...] = (),
                 vouchers: Vouchers | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.specs = specs
        self._clock = clock
        self.preload = preload  # the zygote's ``module:function`` calls (supervisor.zygote)
        self.vouchers = vouchers  # a one-time token per launch (jde_runtime/security/vouching.py)
        self.cwd = cwd
        self.output = output
        self.log_dir = log_dir
        self.children: list[Child] = []
        self._env = env
        self._lock = threading.Lock()
        self._width = max((len(spec.name) for spec in specs), default=8)
        self._sinks: dict[int, LineSink] = {}
        self.stopping = False
        self.restarts: dict[str, int] = {spec.name: 0 for spec in specs}
        self.gave_up: list[str] = []
        self._deaths: dict[str, deque[float]] = {spec.name: deque() for spec in specs}
        self._backoff: dict[str, float] = {}
        self._due: dict[str, tuple[float, ProcessSpec]] = {}  # name → (restart at, spec)
        self.launcher = Launcher(self.say)

    # --- start ----------------------------------------------------------------------------
    def environment(self) -> dict[str, str]:
        env = dict(os.environ if self._env is None else self._env)
        path = env.get("PYTHONPATH", "")
        env["PYTHONPATH"] = str(REPO) + (os.pathsep + path if path else "")
        env["PYTHONUNBUFFERED"] = "1"
        # glibc gives each thread that allocates an arena of its own (Zenoh runs a dozen per
        # process) and keeps what was freed in each: with two per process the stack held
        # 10-30 MB less while driving (e2e_bench, runs side by side), at the same latency.
        env.setdefault("MALLOC_ARENA_MAX", "2")
        return env

    def start(self) -> None:
        """Start every child and its output reader."""
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
        try:
            self.launcher.open(self.environment(), self.cwd,
                               [spec.module for spec in self.specs] + list(self.preload))
            for spec in self.specs:
                self._spawn(spec)
        except OSError:
            self.stop()
            raise
        self.say(f"started {', '.join(f'{c.name} (pid {c.pid})' for c in self.children)}")

    def _spawn(self, spec: ProcessSpec) -> Child:
        vouched = self.vouchers.launch(spec.name) if self.vouchers is not None else {}
        process = self.launcher.launch(spec.name, spec.module, spec.args, self.environment(),
                                       dict(spec.env) | vouched, self.cwd)
        child = Child(spec, process, self._clock())
        child.reader = threading.Thread(target=self._relay, args=(child,),
                                        name=f"relay-{child.name}", daemon=True)
        child.reader.start()
        with self._lock:
            for old in self.children:
                if old.name == spec.name and old.process.stdout is not None:
                    old.process.stdout.close()
            self.children = [c for c in self.children if c.name != spec.name] + [child]
        return child

    def _relay(self, child: Child) -> None:
        log_file = (open(self.log_dir / f"{child.name}.log", "a", encoding="utf-8")  # noqa: SIM115
                    if self.log_dir is not None else None)
        prefix = f"{child.name:<{self._width}} | "
        sink = self._sink(self.output)
        try:
            assert child.process.stdout is not None
            # Read to the end whatever fails below: a child whose pipe is not read blocks.
            for raw in child.process.stdout:
                line = raw.decode("utf-8", errors="replace").rstrip("\n")
                child.tail.append(line)
                if log_file is not None:
                    try:
                        log_file.write(line + "\n")
                        log_file.flush()
                    except OSError as error:  # disk full, file gone: keep draining
                        log_file = _give_up_log(log_file, child.name, error, sink)
                if sink is not None:
                    sink.write(prefix + line + "\n")
        finally:
            if log_file is not None:
                with contextlib.suppress(OSError):
                    log_file.close()

    def _sink(self, stream: IO[str] | None) -> LineSink | None:
        if stream is None:
            return None
        with self._lock:
            sink = self._sinks.get(id(stream))
            if sink is None:
                sink = self._sinks[id(stream)] = LineSink(stream)
            return sink

    def write(self, text: str, *, stream: IO[str] | None = None) -> None:
        """``text`` (a whole line or several) to ``stream`` (default: the output), unprefixed,
        without ever blocking."""
        sink = self._sink(stream or self.output)
        if sink is not None:
            sink.write(text if text.endswith("\n") else text + "\n")

    def close_output(self, timeout: float = 2.0) -> None:
        """Hand the lines still queued to their streams (up to ``timeout`` s) before exiting;
        a stream found closed is pointed at /dev/null so the interpreter's exit is quiet."""
        with self._lock:
            sinks = list(self._sinks.values())
        for sink in sinks:
            sink.close(timeout)

    def say(self, message: str, *, stream: IO[str] | None = None) -> None:
        """One line from the supervisor itself, in the same prefixed style."""
        self.write(f"{'jde':<{self._width}} | {message}\n", stream=stream)

    # --- watch ----------------------------------------------------------------------------
    def newly_dead(self) -> list[Child]:
        """Children that exited since the last call (when not stopping them ourselves)."""
        dead = []
        for child in self.children:
            if not child.reported and not child.running() and not self.stopping:
                child.reported = True
                if child.reader is not None:
                    child.reader.join(timeout=1.0)  # so the tail holds the last words
                dead.append(child)
        return dead

    def death_report(self, child: Child, lines: int = 15) -> str:
        """A loud multi-line report of a dead child: exit status and its last output."""
        code = child.process.returncode
        how = (f"killed by {signal.Signals(-code).name}" if code is not None and code < 0
               else f"exit code {code}")
        bar = "!" * 72
        tail = "\n".join(f"    {line}" for line in list(child.tail)[-lines:]) or "    (no output)"
        return (f"{bar}\n!!! PROCESS {child.name} (pid {child.pid}) DIED: {how}\n"
                f"!!! last output of {child.name}:\n{tail}\n{bar}")

    def alive(self) -> list[str]:
        return [child.name for child in self.children if child.running()]

    def supervise(self, on_death: Callable[[Child], None] | None = None) -> list[Child]:
        """Reap the children that died on their own since the last call (reported to
        ``on_death``), schedule their restarts and start those that are due; return the
        dead. Call it regularly (e.g. every 0.2 s)."""
        if self.launcher.zygote_lost.is_set() and not self.stopping:
            self.launcher.revive()  # the zygote alone: every child runs on
        self.launcher.notice_ready()
        dead = self.newly_dead()
        now = self._clock()
        for child in dead:
            if self.vouchers is not None:  # the runtime releases the name at once
                self.vouchers.ended(child.name)
            if on_death is not None:
                on_death(child)
            self._schedule(child, now)
        for name, (due, spec) in list(self._due.items()):
            if now >= due and not self.stopping:
                del self._due[name]
                self.restarts[name] += 1
                restarted = self._spawn(spec)
                self.say(f"restarted {name} (pid {restarted.pid}, restart "
                         f"{self.restarts[name]})")
        return dead

    def _schedule(self, child: Child, now: float) -> None:
        name = child.name
        deaths = self._deaths[name]
        # Refused by the runtime (another process holds the name, maybe an impostor with a
        # stolen password): never a reason to give up, the name must come back to ours.
        refused = child.spec.refused_code is not None and \
            child.process.returncode == child.spec.refused_code
        if refused:
            self.say(f"{name} was refused by the runtime: another process holds its name "
                     "(an impostor?); retrying until ours has it", stream=sys.stderr)
        else:
            deaths.append(now)
        while deaths and now - deaths[0] > GIVE_UP_WINDOW_S:
            deaths.popleft()
        if len(deaths) >= GIVE_UP_DEATHS:
            self.gave_up.append(name)
            self.say(f"GIVING UP on {name}: {len(deaths)} deaths within "
                     f"{GIVE_UP_WINDOW_S:g} s; it stays down", stream=sys.stderr)
            return
        stable = now - child.started > STABLE_S
        delay = RESTART_BACKOFF_S if stable or name not in self._backoff else min(
            RESTART_BACKOFF_MAX_S, 2 * self._backoff[name])
        self._backoff[name] = delay
        self._due[name] = (now + delay, child.spec)
        self.say(f"restarting {name} in {delay:.1f} s (exit status "
                 f"{child.process.returncode})", stream=sys.stderr)

    def wait(self, stop: threading.Event, on_death: Callable[[Child], None],
             period: float = 0.2) -> None:
        """Supervise until ``stop`` is set (noticed within ``period`` s): every ``period``
        s, at once when a child forked by the zygote (or the zygote) ends, and when a restart
        is due."""
        while not stop.is_set():
            self.supervise(on_death)
            due = min((at for at, _spec in self._due.values()), default=math.inf)
            self.launcher.exited.wait(max(0.0, min(period, due - self._clock())))
            self.launcher.exited.clear()

    # --- stop -----------------------------------------------------------------------------
    def stop(self, grace: float = STOP_GRACE_S) -> list[str]:
        """SIGTERM every child's group, wait up to ``grace`` s, SIGKILL the rest; return the
        names of those that had to be killed. Nothing is left running afterwards."""
        self.stopping = True
        for child in reversed(self.children):
            self._signal(child, signal.SIGTERM)
        deadline = time.monotonic() + grace
        killed = []
        for child in self.children:
            try:
                child.process.wait(max(0.05, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                killed.append(child.name)
                self._signal(child, signal.SIGKILL)
                with contextlib.suppress(subprocess.TimeoutExpired):
                    child.process.wait(5.0)
        for child in self.children:
            if child.reader is not None:
                child.reader.join(timeout=1.0)
            if child.process.stdout is not None:
                child.process.stdout.close()
        self.launcher.close()
        if self.vouchers is not None:
            self.vouchers.close()
        return killed

    @staticmethod
    def _signal(child: Child, signum: int) -> None:
        # Only a child not yet reaped: its pid (= its group id) cannot have been reused.
        if not child.running():
            return
        if isinstance(child.process, AdoptedProcess):  # its group, checked against its reaping
            child.process.send_signal(signum)
            return
        try:
            os.killpg(child.pid, signum)
        except (ProcessLookupError, PermissionError):
            with contextlib.suppress(ProcessLookupError):
                child.process.send_signal(signum)


def _give_up_log(log_file: IO[str], name: str, error: OSError, sink: LineSink | None) -> None:
    """Stop writing a child's log file that cannot be written (the relay goes on)."""
    with contextlib.suppress(OSError):
        log_file.close()
    if sink is not None:
        sink.write(f"{'jde':<8} | cannot write the log of {name} any more: {error}\n")
