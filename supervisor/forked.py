"""How the supervisor starts its children: forked by the stack's zygote (supervisor/zygote.py),
so a start or a restart costs a fork instead of an interpreter importing everything, or
spawned as ``python -m supervisor.guarded MODULE`` when no zygote is available (not Linux,
``JDE_ZYGOTE=0``, a zygote that failed to start, or a child whose own environment changes
what an interpreter reads at its start).

The zygote is only a fork server: its children are re-parented to the supervisor, a child
subreaper that reaps them and signals them (supervisor/subreaper.py), and their parent-death
signal follows the supervisor. A zygote that dies costs no child: the supervisor reports it
and starts a new one right away (waited for at the next start of a child), at most
ZYGOTE_STARTS within ZYGOTE_WINDOW_S, after which children are spawned.
"""

from __future__ import annotations

import contextlib
import json
import os
import queue
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

from supervisor.subreaper import AdoptedProcess, become_subreaper
from supervisor.titles import command_title

SWITCH = "JDE_ZYGOTE"  # "0": never fork from a zygote
READY_TIMEOUT_S = 120.0  # s wall: the zygote's imports and kernel caches, on a loaded machine
REPLY_TIMEOUT_S = 10.0  # s wall: a fork is milliseconds; no answer = a zygote gone wrong
ZYGOTE_STARTS = 3  # zygotes started at most within ZYGOTE_WINDOW_S, then children are spawned
ZYGOTE_WINDOW_S = 60.0
MAX_PACKET = 1 << 16
STARTUP_ONLY = ("PYTHON", "NUMBA_", "OPENBLAS_", "OMP_", "MKL_", "MALLOC_")
"""Prefixes of variables an interpreter or a preloaded library reads only when it starts: a
child whose own environment sets one is spawned (the zygote started without it)."""


class ZygoteUnavailable(RuntimeError):
    """The zygote cannot start a child (it is gone, refused to serve, or does not answer)."""


Process = subprocess.Popen[bytes] | AdoptedProcess
"""A child of the supervisor, spawned or forked."""


class Zygote:
    """One running zygote: ``wait_ready`` for it, ``spawn`` children from it, ``close`` it.
    Started from the thread that will live as long as the supervisor (its parent-death
    signal follows that thread)."""

    def __init__(self, env: dict[str, str], cwd: Path | None, modules: list[str],
                 on_lost: Callable[[str], None]) -> None:
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        # One BLAS thread: the zygote must hold no thread when it forks (the OpenBLAS pool
        # would be one), and a stack of many processes gains nothing from a pool in each.
        env = {"OPENBLAS_NUM_THREADS": "1", **env}
        try:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "supervisor.zygote", str(os.getpid()),
                 str(theirs.fileno()), *modules], cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL, pass_fds=[theirs.fileno()], start_new_session=True)
        except OSError:
            ours.close()
            raise
        finally:
            theirs.close()
        self.pid = self.process.pid
        self.dead = False
        self.ready = False
        self.failed: list[str] = []  # preloads that failed (reported by the supervisor)
        self.seconds = 0.0  # its imports and warm-ups, s wall
        self.recompiled = False  # it started again after numba compiled kernels
        self._control = ours
        self._on_lost = on_lost
        self._closing = False
        self._replies: queue.Queue[dict | None] = queue.Queue()
        self._lock = threading.Lock()
        self._reader = threading.Thread(target=self._read, name="zygote-reader", daemon=True)
        self._reader.start()

    def wait_ready(self) -> None:
        """Wait for its imports; raises :class:`ZygoteUnavailable` when it does not become
        ready (and closes it)."""
        if self.ready:
            return
        ready = self._reply(READY_TIMEOUT_S)
        if not isinstance(ready, dict) or ready.get("op") != "ready":
            self.close(grace=1.0)
            reason = ready.get("reason") if isinstance(ready, dict) else None
            raise ZygoteUnavailable(reason or "it did not become ready")
        self.failed = list(ready.get("failed", []))
        self.seconds = float(ready.get("seconds", 0.0))
        self.recompiled = bool(ready.get("recompiled", False))
        self.ready = True

    def answered(self) -> bool:
        """It has said whether it is ready (``wait_ready`` returns at once)."""
        return self.ready or not self._replies.empty()

    def spawn(self, name: str, title: str, module: str, argv: list[str], env: dict[str, str],
              exited: threading.Event) -> AdoptedProcess:
        """Fork a child running ``python -m module argv...`` with ``env``, named ``name``
        (``ps -o comm``, ``top``) and ``title`` (``ps aux``, ``pgrep -f``); its stdout and
        stderr are the returned process's ``stdout``; ``exited`` is set when it ends."""
        read, write = os.pipe()
        try:
            with self._lock:
                if self.dead:
                    raise ZygoteUnavailable("it died")
                request = json.dumps({"op": "spawn", "name": name, "title": title,
                                      "module": module, "argv": argv, "env": env}).encode()
                try:
                    socket.send_fds(self._control, [request], [write])
                except OSError as error:
                    raise ZygoteUnavailable(f"cannot reach it: {error}") from error
                finally:
                    os.close(write)
                reply = self._reply(REPLY_TIMEOUT_S)
                child = self._adopt(reply, exited)
        except BaseException:
            os.close(read)
            raise
        child.stdout = os.fdopen(read, "rb")
        return child

    def _adopt(self, reply: dict | None, exited: threading.Event) -> AdoptedProcess:
        if reply is not None and reply.get("op") == "spawned":
            try:
                return AdoptedProcess(int(reply["pid"]), exited)
            except OSError as error:  # ended and reaped already: not one of ours
                raise ZygoteUnavailable(f"the child is gone: {error}") from error
        if reply is None and not self.dead:
            self.process.kill()  # a late answer would be taken for the next start's
        if reply is None:
            raise ZygoteUnavailable("no answer to a start")
        raise ZygoteUnavailable(str(reply.get("error")))

    def close(self, grace: float = 5.0) -> None:
        """Hang up (the zygote exits at EOF); SIGKILL it if it is still there after
        ``grace`` s. Its children run on."""
        self._closing = True
        with contextlib.suppress(OSError):
            self._control.shutdown(socket.SHUT_WR)
        try:
            self.process.wait(grace)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(5.0)
        self._reader.join(timeout=grace)
        self._control.close()

    def _reply(self, timeout: float) -> dict | None:
        try:
            return self._replies.get(timeout=timeout)
        except queue.Empty:
            return None

    def _read(self) -> None:
        try:
            while True:
                data = self._control.recv(MAX_PACKET)
                if not data:
                    break
                self._replies.put(json.loads(data))
        except (OSError, ValueError):
            pass
        finally:
            self._lost()

    def _lost(self) -> None:
        self.dead = True
        self._replies.put(None)
        if not self._closing:
            try:
                status = self.process.wait(5.0)
            except subprocess.TimeoutExpired:
                status = None
            self._on_lost(f"the zygote (pid {self.pid}) ended (exit status {status}); "
                          "every child runs on, a new zygote is started")


class Launcher:
    """Starts the supervisor's children, through a zygote whenever one is available. Its
    methods are called from the supervisor's main thread (the zygote's parent thread)."""

    def __init__(self, say: Callable[[str], None]) -> None:
        self._say = say
        self.exited = threading.Event()  # set when a child forked by a zygote ends
        self.zygote_lost = threading.Event()  # set when the zygote dies on its own
        self._zygote: Zygote | None = None
        self._starts: deque[float] = deque()  # when each zygote was started (monotonic s)
        self._spawn_only = False
        self._setup: tuple[dict[str, str], Path | None, list[str]] = ({}, None, [])

    def open(self, env: dict[str, str], cwd: Path | None, modules: list[str]) -> None:
        """Start the zygote (preloading what ``modules`` import), unless ``JDE_ZYGOTE=0``
        in ``env`` or the platform has no pidfd or subreaper; failing that, children are
        spawned."""
        self._setup = (env, cwd, list(dict.fromkeys(modules)))
        self._spawn_only = (env.get(SWITCH, "1") == "0" or not hasattr(os, "pidfd_open")
                            or not become_subreaper())
        if not self._spawn_only:
            self._start_zygote()
            self._usable_zygote()

    def launch(self, name: str, module: str, args: tuple[str, ...], env: dict[str, str],
               own_env: dict[str, str], cwd: Path | None) -> Process:
        """Child ``name`` running ``python -m module args...``: forked with ``env`` plus
        ``own_env`` when a zygote can, else spawned (with the parent-death signal); shown in
        ``ps`` as the command that would start it alone."""
        title = command_title(module, args)
        zygote = self._usable_zygote()
        if zygote is not None and not any(key.startswith(STARTUP_ONLY) for key in own_env):
            try:
                return zygote.spawn(name, title, module, list(args), {**env, **own_env},
                                    self.exited)
            except ZygoteUnavailable as error:
                self._say(f"the zygote cannot start {module} ({error}); spawning it")
        return subprocess.Popen(
            [sys.executable, "-m", "supervisor.guarded", str(os.getpid()), name, title, module,
             *args], cwd=cwd, env={**env, **own_env}, stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)

    def revive(self) -> None:
        """A new zygote for one that died (its imports go on while the children run; the
        next start waits for them)."""
        self.zygote_lost.clear()
        if self._zygote is not None and self._zygote.dead:
            self._zygote.close(grace=1.0)
            self._zygote = None
            self._start_zygote()

    def notice_ready(self) -> None:
        """Report a new zygote as soon as it is ready, without waiting for it."""
        if self._zygote is not None and not self._zygote.ready and self._zygote.answered():
            self._usable_zygote()

    @property
    def zygote_pid(self) -> int | None:
        """The running zygote's pid (part of the stack's memory), None when spawning."""
        return self._zygote.pid if self._zygote is not None and not self._zygote.dead else None

    def close(self) -> None:
        if self._zygote is not None:
            self._zygote.close()
            self._zygote = None

    def _usable_zygote(self) -> Zygote | None:
        self.revive()
        zygote = self._zygote
        if zygote is None or zygote.ready:
            return zygote
        try:
            zygote.wait_ready()
        except ZygoteUnavailable as error:
            self._say(f"no zygote ({error}): children are spawned")
            self._zygote = None
            self._spawn_only = True
            return None
        failed = "; failed to preload: " + "; ".join(zygote.failed) if zygote.failed else ""
        self._say(f"zygote ready (pid {zygote.pid}, imports and kernels in "
                  f"{zygote.seconds:.1f} s){failed}")
        return zygote

    def _start_zygote(self) -> None:
        now = time.monotonic()
        while self._starts and now - self._starts[0] > ZYGOTE_WINDOW_S:
            self._starts.popleft()
        if self._spawn_only or len(self._starts) >= ZYGOTE_STARTS:
            if not self._spawn_only:
                self._say(f"{ZYGOTE_STARTS} zygotes within {ZYGOTE_WINDOW_S:g} s: children "
                          "are spawned from now on")
            self._spawn_only = True
            return
        self._starts.append(now)
        env, cwd, modules = self._setup
        try:
            self._zygote = Zygote(env, cwd, modules, self._lost)
        except OSError as error:
            self._say(f"no zygote ({error}): children are spawned")
            self._spawn_only = True

    def _lost(self, message: str) -> None:
        self._say(message)
        self.zygote_lost.set()
        self.exited.set()  # wakes the supervisor's wait, which revives it
