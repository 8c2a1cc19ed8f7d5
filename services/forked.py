"""How the supervisor starts its children: forked by the stack's zygote (services/zygote.py),
so a start or a restart costs a fork instead of an interpreter importing everything, or
spawned as ``python -m services.guarded MODULE`` when no zygote is available (not Linux,
``JDE_ZYGOTE=0``, a zygote that failed to start, or a child whose own environment changes
what an interpreter reads at its start).

The zygote is the children's parent and reaps them; it reports each exit status over its
control socket, and signals a child's process group on request only while it has not reaped
it (so a reused pid is never signalled). A zygote that dies takes its children with it
(their parent-death signal): they are reported dead (SIGKILL, sent to their groups to be
sure) and the next start brings up a new zygote.
"""

from __future__ import annotations

import contextlib
import json
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import IO

SWITCH = "JDE_ZYGOTE"  # "0": never fork from a zygote
READY_TIMEOUT_S = 120.0  # s wall: the zygote's imports and kernel caches, on a loaded machine
REPLY_TIMEOUT_S = 10.0  # s wall: a fork is milliseconds; no answer = a zygote gone wrong
ZYGOTE_STARTS = 3  # zygotes started at most, then children are spawned
MAX_PACKET = 1 << 16
STARTUP_ONLY = ("PYTHON", "NUMBA_", "OPENBLAS_", "OMP_", "MKL_", "MALLOC_")
"""Prefixes of variables an interpreter or a preloaded library reads only when it starts: a
child whose own environment sets one is spawned (the zygote started without it)."""


class ZygoteUnavailable(RuntimeError):
    """The zygote cannot start a child (it is gone, refused to serve, or does not answer)."""


class ForkedProcess:
    """A child forked by the zygote, with the part of :class:`subprocess.Popen` the
    supervisor uses (``pid``, ``stdout``, ``returncode``, ``poll``, ``wait``,
    ``send_signal``, ``kill``); signals go to its whole process group."""

    def __init__(self, zygote: Zygote, pid: int) -> None:
        self.pid = pid
        self.stdout: IO[bytes] | None = None
        self.returncode: int | None = None
        self._zygote = zygote
        self._ended = threading.Event()

    def poll(self) -> int | None:
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        if not self._ended.wait(timeout):
            raise subprocess.TimeoutExpired(f"pid {self.pid}", timeout or 0.0)
        assert self.returncode is not None
        return self.returncode

    def send_signal(self, signum: int) -> None:
        self._zygote.signal(self.pid, signum)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)

    def ended(self, returncode: int) -> None:
        self.returncode = returncode
        self._ended.set()


Process = subprocess.Popen[bytes] | ForkedProcess
"""A child of the supervisor, spawned or forked."""


class Zygote:
    """One running zygote: ``spawn`` children from it, ``close`` it. Raises
    :class:`ZygoteUnavailable` when it does not become ready."""

    def __init__(self, env: dict[str, str], cwd: Path | None, modules: list[str],
                 on_lost: Callable[[str], None], exited: threading.Event) -> None:
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        # One BLAS thread: the zygote must hold no thread when it forks (the OpenBLAS pool
        # would be one), and a stack of many processes gains nothing from a pool in each.
        env = {"OPENBLAS_NUM_THREADS": "1", **env}
        try:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "services.zygote", str(os.getpid()),
                 str(theirs.fileno()), *modules], cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL, pass_fds=[theirs.fileno()], start_new_session=True)
        except OSError:
            ours.close()
            raise
        finally:
            theirs.close()
        self.pid = self.process.pid
        self.dead = False
        self.failed: list[str] = []  # preloads that failed (reported by the supervisor)
        self.seconds = 0.0  # its imports and warm-ups, s wall
        self._control = ours
        self._on_lost = on_lost
        self._exited = exited
        self._closing = False
        self._replies: queue.Queue[dict | ForkedProcess | None] = queue.Queue()
        self._children: dict[int, ForkedProcess] = {}
        self._lock = threading.Lock()
        self._reader = threading.Thread(target=self._read, name="zygote-reader", daemon=True)
        self._reader.start()
        ready = self._reply(READY_TIMEOUT_S)
        if not isinstance(ready, dict) or ready.get("op") != "ready":
            self.close(grace=1.0)
            reason = ready.get("reason") if isinstance(ready, dict) else None
            raise ZygoteUnavailable(reason or "it did not become ready")
        self.failed = list(ready.get("failed", []))
        self.seconds = float(ready.get("seconds", 0.0))

    def spawn(self, name: str, module: str, argv: list[str],
              env: dict[str, str]) -> ForkedProcess:
        """Fork a child running ``python -m module argv...`` with ``env``, named ``name`` (in
        ``ps``, ``top``); its stdout and stderr are the returned process's ``stdout``."""
        read, write = os.pipe()
        try:
            with self._lock:
                if self.dead:
                    raise ZygoteUnavailable("it died")
                request = json.dumps({"op": "spawn", "name": name, "module": module,
                                      "argv": argv, "env": env}).encode()
                try:
                    socket.send_fds(self._control, [request], [write])
                except OSError as error:
                    raise ZygoteUnavailable(f"cannot reach it: {error}") from error
                finally:
                    os.close(write)
                reply = self._reply(REPLY_TIMEOUT_S)
        except BaseException:
            os.close(read)
            raise
        if not isinstance(reply, ForkedProcess):
            os.close(read)
            if reply is None or self.dead:
                self.process.kill()  # a late answer would be taken for the next start's
                raise ZygoteUnavailable("no answer to a start")
            raise ZygoteUnavailable(str(reply.get("error")))
        reply.stdout = os.fdopen(read, "rb")
        return reply

    def signal(self, pid: int, signum: int) -> None:
        """``signum`` to the group of child ``pid``, if the zygote has not reaped it yet."""
        with contextlib.suppress(OSError):  # a zygote gone took its children with it
            self._control.send(json.dumps({"op": "signal", "pid": pid,
                                           "signal": int(signum)}).encode())

    def close(self, grace: float = 5.0) -> None:
        """Hang up (the zygote exits at EOF and any child left gets its parent-death
        signal); SIGKILL it if it is still there after ``grace`` s."""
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

    def _reply(self, timeout: float) -> dict | ForkedProcess | None:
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
                message = json.loads(data)
                if message["op"] == "exit":
                    child = self._children.pop(message["pid"], None)
                    if child is not None:
                        child.ended(os.waitstatus_to_exitcode(message["status"]))
                        self._exited.set()
                elif message["op"] == "spawned":
                    # Registered here, before the exit that may follow it, never after.
                    child = self._children[message["pid"]] = ForkedProcess(self, message["pid"])
                    self._replies.put(child)
                else:
                    self._replies.put(message)
        except (OSError, ValueError, KeyError):
            pass
        finally:
            self._lost()

    def _lost(self) -> None:
        self.dead = True
        orphans = list(self._children.values())
        self._children.clear()
        for child in orphans:  # dying of their parent-death signal already
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(child.pid, signal.SIGKILL)
            child.ended(-signal.SIGKILL)
        self._exited.set()
        self._replies.put(None)
        if not self._closing:
            try:
                status = self.process.wait(5.0)
            except subprocess.TimeoutExpired:
                status = None
            self._on_lost(f"the zygote (pid {self.pid}) ended (exit status {status}); "
                          f"{len(orphans)} child(ren) died with it")


class Launcher:
    """Starts the supervisor's children, through a zygote whenever one is available."""

    def __init__(self, say: Callable[[str], None]) -> None:
        self._say = say
        self.exited = threading.Event()  # set when the zygote reports a child's end
        self._zygote: Zygote | None = None
        self._starts = 0
        self._setup: tuple[dict[str, str], Path | None, list[str]] = ({}, None, [])

    def open(self, env: dict[str, str], cwd: Path | None, modules: list[str]) -> None:
        """Start the zygote (preloading what ``modules`` import), unless ``JDE_ZYGOTE=0``
        in ``env`` or the platform has no pidfd; failing that, children are spawned."""
        self._setup = (env, cwd, list(dict.fromkeys(modules)))
        if env.get(SWITCH, "1") != "0" and hasattr(os, "pidfd_open"):
            self._start_zygote()

    def launch(self, name: str, module: str, args: tuple[str, ...], env: dict[str, str],
               own_env: dict[str, str], cwd: Path | None) -> Process:
        """Child ``name`` running ``python -m module args...``: forked with ``env`` plus
        ``own_env`` when a zygote can, else spawned (with the parent-death signal)."""
        zygote = self._usable_zygote()
        if zygote is not None and not any(key.startswith(STARTUP_ONLY) for key in own_env):
            try:
                return zygote.spawn(name, module, list(args), {**env, **own_env})
            except ZygoteUnavailable as error:
                self._say(f"the zygote cannot start {module} ({error}); spawning it")
        return subprocess.Popen(
            [sys.executable, "-m", "services.guarded", str(os.getpid()), module, *args],
            cwd=cwd, env={**env, **own_env}, stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)

    @property
    def zygote_pid(self) -> int | None:
        """The running zygote's pid (part of the stack's memory), None when spawning."""
        return self._zygote.pid if self._zygote is not None and not self._zygote.dead else None

    def close(self) -> None:
        if self._zygote is not None:
            self._zygote.close()
            self._zygote = None

    def _usable_zygote(self) -> Zygote | None:
        if self._zygote is not None and self._zygote.dead:
            self._zygote.close(grace=1.0)
            self._zygote = None
            if self._starts < ZYGOTE_STARTS:
                self._start_zygote()
        return self._zygote

    def _start_zygote(self) -> None:
        self._starts += 1
        env, cwd, modules = self._setup
        try:
            self._zygote = Zygote(env, cwd, modules, self._say, self.exited)
        except (ZygoteUnavailable, OSError) as error:
            self._say(f"no zygote ({error}): children are spawned")
            self._starts = ZYGOTE_STARTS
            return
        failed = "; failed to preload: " + "; ".join(self._zygote.failed) \
            if self._zygote.failed else ""
        self._say(f"zygote ready (pid {self._zygote.pid}, imports and kernels in "
                  f"{self._zygote.seconds:.1f} s){failed}")
