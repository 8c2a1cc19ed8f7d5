"""``python -m supervisor.zygote PARENT_PID CONTROL_FD MODULE...``: the supervisor's fork server.

Starting a Python process of the stack costs seconds on a loaded machine, nearly all of it
imports (numpy, numba, scipy, zenoh, the framework) and numba loading its cached kernels, and
every process keeps its own copy of them. The zygote pays that once: it imports what the
MODULEs (the children's main modules) import, makes the calls given as ``module:function``
(the stack's: import the registered schemas, parse the parameter files), and runs the
project's kernel ``warm_up()`` functions; then it forks
one child per request of the supervisor, which runs its MODULE as ``__main__``. A start or a
restart costs a fork, and the children share the imported pages copy-on-write. When numba had
to compile kernels missing from its cache (a fresh clone), the zygote starts itself again
(``JDE_ZYGOTE_RESTARTED`` set, once), loading them from the cache: otherwise the compiler's
memory, some 120 MB, would be copied into every child.

Forking is safe because the zygote never opens a Zenoh session (a process forked after one is
open cannot open a working one) and runs no thread but its own (checked before it serves);
it installs no signal handler and configures no logging, and a child gets back the signal
dispositions the zygote started with. Each child gets its own session and process group,
stdin from /dev/null, stdout and stderr on the pipe the supervisor sent with the request.

The zygote is no child's parent, so its death costs no child: it forks an intermediate that
forks the child and exits at once, and the child is re-parented to the supervisor (a child
subreaper, see :mod:`supervisor.subreaper`), which reaps it. Only then does the child arm its
parent-death signal, so that it follows the supervisor (armed while the intermediate was its
parent, it would fire as that exits); a child that finds itself re-parented to anyone else
(the supervisor died meanwhile) exits. The zygote itself dies with the supervisor (its
parent-death signal, and EOF on its control socket).

On CONTROL_FD (a SOCK_SEQPACKET Unix socket, one JSON object per packet) the supervisor sends
``{"op": "spawn", "name", "title", "module", "argv", "env"}`` with the output pipe's write
end attached. The zygote answers ``{"op": "ready", "failed", "seconds", "recompiled"}``
once (or ``{"op": "unfit", "reason"}`` and exits), then per spawn ``{"op": "spawned",
"pid"}`` (sent by the intermediate, so it arrives even when the zygote dies between the two
forks) or ``{"op": "error", "error"}``. At EOF it exits.
"""

from __future__ import annotations

import signal

# Before any import that could install one: a child restores these (a fresh interpreter's).
STARTUP_DISPOSITIONS = {signum: signal.getsignal(signum) for signum in signal.valid_signals()
                        if signum not in (signal.SIGKILL, signal.SIGSTOP)}

import ast  # noqa: E402 - after the snapshot above
import gc  # noqa: E402
import importlib  # noqa: E402
import importlib.util  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import runpy  # noqa: E402
import socket  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from supervisor.guarded import die_with, show_as  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
MAX_PACKET = 1 << 20  # bytes: a request carries a whole environment
RECOMPILED = "JDE_ZYGOTE_RESTARTED"  # set when the zygote restarted after compiling: once
REPARENT_TIMEOUT_S = 5.0  # s wall: the intermediate exits right after forking the child


def send(control: socket.socket, **message: object) -> None:
    control.send(json.dumps(message).encode())


def imports_of(module: str) -> list[str]:
    """The modules ``module``'s source imports at its top level (what ``python -m module``
    imports before its own code runs), without running it: a main module need not guard its
    side effects."""
    spec = importlib.util.find_spec(module)
    if spec is None or spec.origin is None or not spec.origin.endswith(".py"):
        return []
    tree = ast.parse(Path(spec.origin).read_text(encoding="utf-8"))
    package = module if spec.submodule_search_locations else module.rpartition(".")[0]
    names = []
    for node in tree.body:
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module != "__future__":
            base = importlib.util.resolve_name("." * node.level + (node.module or ""), package) \
                if node.level else node.module or ""
            names.append(base)
    return names


def preload(main_modules: list[str]) -> list[str]:
    """Import what the processes import, make the ``module:function`` calls among
    ``main_modules`` (the stack's own preloads) and warm the project's kernels; returns what
    failed (the child then meets the same error itself, in its own log)."""
    failed = []
    calls = [entry for entry in main_modules if ":" in entry]
    mains = [entry for entry in main_modules if ":" not in entry]
    wanted = [name for module in mains for name in _or_fail(imports_of, module, failed)]
    for name in wanted:
        _or_fail(importlib.import_module, name, failed)
    for entry in calls:
        module, _, function = entry.partition(":")
        _or_fail(lambda _entry, m=module, f=function: getattr(importlib.import_module(m), f)(),
                 entry, failed)
    for name, module in sorted(sys.modules.items()):
        warm_up = getattr(module, "warm_up", None)
        source = getattr(module, "__file__", None) or ""
        if (callable(warm_up) and getattr(warm_up, "__module__", None) == name
                and Path(source).resolve().is_relative_to(REPO)):
            _or_fail(lambda _name, call=warm_up: call(), name, failed)
    return failed


def compiled_anew() -> bool:
    """True when numba compiled a project kernel rather than loading it from its cache."""
    if "numba" not in sys.modules:
        return False
    from numba.core.registry import CPUDispatcher

    for module in list(sys.modules.values()):
        source = getattr(module, "__file__", None) or ""
        if source and Path(source).resolve().is_relative_to(REPO) and any(
                isinstance(value, CPUDispatcher) and value.stats.cache_misses
                for value in vars(module).values()):
            return True
    return False


def _or_fail(call, name: str, failed: list[str]):  # noqa: ANN001, ANN202 - local helper
    try:
        return call(name) or []
    except Exception as error:  # noqa: BLE001 - any failure of a preload is only reported
        failed.append(f"{name}: {type(error).__name__}: {error}")
        return []


def serve(control: socket.socket) -> dict | None:
    """Fork children on request until the supervisor hangs up. Returns the request inside a
    forked child (which then runs it), None in the zygote at EOF."""
    while True:
        data, fds, _flags, _address = socket.recv_fds(control, MAX_PACKET, 1)
        if not data:
            return None
        try:
            request = json.loads(data)
            check_spawn(request)
            out = fds.pop()
        except (ValueError, KeyError, IndexError, TypeError) as error:
            send(control, op="error", error=f"bad request: {error!r}")
            continue
        finally:
            for extra in fds:
                os.close(extra)
        sys.stdout.flush()
        sys.stderr.flush()
        try:
            intermediate = os.fork()
        except OSError as error:
            os.close(out)
            send(control, op="error", error=f"fork: {error}")
            continue
        if intermediate == 0:
            request["intermediate"] = os.getpid()
            if fork_child(control):
                become_child(control, out)
                return request
        os.close(out)
        # Reaped at once: it only forks the child, sends its pid and exits.
        os.waitpid(intermediate, 0)


def fork_child(control: socket.socket) -> bool:
    """In the intermediate: fork the child (True in it); here send its pid and exit."""
    try:
        pid = os.fork()
    except OSError as error:
        send(control, op="error", error=f"fork: {error}")
        os._exit(1)
    if pid == 0:
        return True
    send(control, op="spawned", pid=pid)
    os._exit(0)


def check_spawn(request: dict) -> None:
    """Raise ValueError on a spawn request the child could not run."""
    strings = [request.get("name"), request.get("title"), request.get("module"),
               *request.get("argv", [None])]
    env = request.get("env")
    if not isinstance(env, dict) or not all(isinstance(text, str) for text in
                                            [*strings, *env, *env.values()]):
        raise ValueError("name, title, module, argv and env must be strings")


def become_child(control: socket.socket, out: int) -> None:
    """In the forked child: drop the zygote's descriptors and take the child's own."""
    control.close()
    os.setsid()
    devnull = os.open(os.devnull, os.O_RDONLY)
    os.dup2(devnull, 0)
    os.close(devnull)
    os.dup2(out, 1)
    os.dup2(out, 2)
    os.close(out)


def follow(supervisor: int, intermediate: int) -> bool:
    """Wait to be re-parented from the intermediate (exiting now) to the supervisor, then
    arm the parent-death signal; False when the supervisor is not our parent then."""
    deadline = time.monotonic() + REPARENT_TIMEOUT_S
    while os.getppid() == intermediate and time.monotonic() < deadline:
        time.sleep(0.0005)
    return die_with(supervisor)


def run(request: dict, supervisor: int) -> None:
    """In the forked child: become ``python -m MODULE ARGV...`` with the request's env, shown
    in ``ps`` as the request's title (the command that would start it alone)."""
    if not follow(supervisor, request["intermediate"]):
        os._exit(1)
    for signum, disposition in STARTUP_DISPOSITIONS.items():
        if disposition is not None and signal.getsignal(signum) != disposition:
            signal.signal(signum, disposition)
    show_as(request["title"], request["name"])
    gc.enable()
    os.environ.clear()
    os.environ.update(request["env"])
    numpy_random = sys.modules.get("numpy.random")
    if numpy_random is not None:  # its global generator was seeded once, in the zygote
        numpy_random.seed()
    module = request["module"]
    sys.modules.pop(module, None)  # run fresh as __main__, as ``python -m`` does
    sys.argv = [module, *request["argv"]]
    runpy.run_module(module, run_name="__main__", alter_sys=True)


def main() -> None:
    parent, control_fd, *main_modules = sys.argv[1:]
    if not die_with(int(parent)):
        sys.exit(1)
    show_as(f"jde-zygote (fork server of pid {parent})", "jde-zygote")
    # The collector would write to every imported object's header in each child, copying the
    # shared pages: keep it off here and freeze what the imports made before forking.
    gc.disable()
    control = socket.socket(fileno=int(control_fd))
    began = time.monotonic()
    failed = preload(main_modules)
    if compiled_anew() and RECOMPILED not in os.environ:
        # A fresh clone: numba compiled kernels and wrote them to its cache. The compiler's
        # memory (some 120 MB) would be copied into every child: start again, loading them.
        os.environ[RECOMPILED] = "1"
        os.execv(sys.executable, [sys.executable, "-m", "supervisor.zygote", *sys.argv[1:]])
    gc.freeze()
    threads = len(os.listdir("/proc/self/task"))
    if threads != 1:
        send(control, op="unfit", reason=f"{threads} threads after the imports (a fork "
                                         "would copy their locks held)")
        sys.exit(1)
    send(control, op="ready", failed=failed, seconds=round(time.monotonic() - began, 2),
         recompiled=RECOMPILED in os.environ)
    request = serve(control)
    if request is not None:
        run(request, int(parent))


if __name__ == "__main__":
    main()
