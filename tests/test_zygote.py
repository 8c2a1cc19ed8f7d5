"""The supervisor's zygote: children forked from a pre-imported process talk Zenoh, start
with a state of their own, are the supervisor's children (not the zygote's), show the command
that would start them alone, are restarted when killed, outlive the zygote, die with the
supervisor; without a zygote (``JDE_ZYGOTE=0``) children are spawned as before."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from bringup.composition import PRELOAD
from harness.up_process import REPO, alive
from supervisor.subreaper import AdoptedProcess
from supervisor.supervision import Child, ProcessSpec, Supervisor
from tests.conftest import wait_until

# A child that reports, over Zenoh, what it inherited, until SIGTERM.
ECHO = '''
import json, os, signal, sys, time
import numpy as np
import zenoh
from jde_runtime.transport.zenoh_session import ZenohSettings, make_config
listed = os.listdir("/proc/self/fd")  # its own descriptor is closed by now: filtered below
report = {
    "pid": os.getpid(), "ppid": os.getppid(), "pgid": os.getpgid(0), "sid": os.getsid(0),
    "fds": sorted(int(fd) for fd in listed if os.path.exists(f"/proc/self/fd/{fd}")),
    "stdin": os.readlink("/proc/self/fd/0"),
    "sigterm": signal.getsignal(signal.SIGTERM) == signal.SIG_DFL,
    "sigint": signal.getsignal(signal.SIGINT) is signal.default_int_handler,
    "random": float(np.random.random()), "tag": os.environ.get("ECHO_TAG"),
    "argv": sys.argv[1:], "main": __name__,
}
from jde_runtime.plumbing.process import stop_on_signals
stop = stop_on_signals()
endpoint, key = sys.argv[1:3]
print("echo up", flush=True)
with zenoh.open(make_config(ZenohSettings(router=endpoint))) as session:
    while not stop.wait(0.1):
        session.put(key, json.dumps(report))
print("echo done", flush=True)
'''


class Reports:
    """The latest report of every echo child, by pid."""

    def __init__(self, session: zenoh.Session, key: str) -> None:
        self.by_pid: dict[int, dict] = {}
        self._lock = threading.Lock()
        self._subscriber = session.declare_subscriber(key, self._add)

    def _add(self, sample: zenoh.Sample) -> None:
        report = json.loads(sample.payload.to_bytes())
        with self._lock:
            self.by_pid[report["pid"]] = report

    def of(self, pid: int, timeout: float = 60.0) -> dict:
        return wait_until(lambda: self.by_pid.get(pid), timeout, interval=0.05,
                          what=f"a Zenoh report from pid {pid}")


@pytest.fixture
def echo(tmp_path: Path, router_endpoint: str, client: zenoh.Session, robot: str):
    """Makes supervisors of echo children (stopped at the end) and their Zenoh reports."""
    (tmp_path / "echo.py").write_text(ECHO)
    key = f"zytest/{robot}/report"
    reports = Reports(client, key)
    made: list[Supervisor] = []

    def make(*names: str, preload: tuple[str, ...] = (), **env: str) -> Supervisor:
        specs = [ProcessSpec(name, "echo", (router_endpoint, key), (("ECHO_TAG", name),))
                 for name in names]
        supervisor = Supervisor(specs, output=None, log_dir=tmp_path / "logs", cwd=tmp_path,
                                env=dict(os.environ, PYTHONPATH=str(tmp_path), **env),
                                preload=preload)
        made.append(supervisor)
        supervisor.start()
        return supervisor

    yield make, reports
    for supervisor in made:
        supervisor.stop()


def zygote_pid(supervisor: Supervisor) -> int:
    zygote = supervisor.launcher._zygote
    assert zygote is not None, "no zygote"
    return zygote.pid


def restarted(supervisor: Supervisor, name: str, count: int) -> Child:
    """Supervise until ``name`` was restarted ``count`` times; its new child."""
    def done() -> bool:
        supervisor.supervise()
        return supervisor.restarts[name] >= count

    wait_until(done, 60, interval=0.1, what=f"restart {count} of {name}")
    return next(child for child in supervisor.children if child.name == name)


def test_children_forked_by_the_zygote_talk_zenoh_with_a_state_of_their_own(echo):
    make, reports = echo
    supervisor = make("echo-a", "echo-b")
    zygote = zygote_pid(supervisor)
    children = {child.name: child for child in supervisor.children}
    assert all(isinstance(child.process, AdoptedProcess) for child in children.values())
    assert Path(f"/proc/{zygote}/comm").read_text().strip() == "jde-zygote"
    seen = {name: reports.of(child.pid) for name, child in children.items()}
    for name, report in seen.items():
        assert report["ppid"] == os.getpid()  # adopted by the supervisor, not the zygote's
        assert report["pgid"] == report["sid"] == report["pid"]  # a session of its own
        assert report["fds"] == [0, 1, 2], report["fds"]  # nothing of the zygote's
        assert report["stdin"] == os.devnull
        assert report["sigterm"] and report["sigint"]  # a fresh interpreter's handlers
        assert report["tag"] == name and report["main"] == "__main__"
        assert Path(f"/proc/{report['pid']}/comm").read_text().strip() == name  # in ps, top
        # ps aux, pgrep -f, top -c: the command that would start it alone, not the zygote's
        cmdline = Path(f"/proc/{report['pid']}/cmdline").read_bytes().replace(b"\0", b" ")
        assert cmdline.decode().strip() == f"python -m echo {report['argv'][0]} " \
            f"{report['argv'][1]}", cmdline
        assert report["argv"][1].endswith("/report")
    assert seen["echo-a"]["random"] != seen["echo-b"]["random"]  # numpy reseeded per child
    # Output relayed line by line, under the child's name.
    wait_until(lambda: all("echo up" in child.tail for child in children.values()), 30,
               interval=0.05, what="the children's first line")

    assert supervisor.stop() == []  # both ended on SIGTERM, none needed SIGKILL
    assert [child.process.returncode for child in children.values()] == [0, 0]
    assert all("echo done" in child.tail for child in children.values())
    assert not alive(zygote)


def test_a_killed_child_is_reported_with_its_status_and_restarted(echo):
    make, reports = echo
    supervisor = make("echo")
    old = supervisor.children[0]
    reports.of(old.pid)
    os.kill(old.pid, signal.SIGKILL)
    new = restarted(supervisor, "echo", 1)
    assert "killed by SIGKILL" in supervisor.death_report(old)
    assert old.process.returncode == -signal.SIGKILL
    assert new.pid != old.pid and isinstance(new.process, AdoptedProcess)
    assert reports.of(new.pid)["ppid"] == os.getpid()


def test_a_dead_zygote_costs_no_child_and_a_new_one_alone_takes_its_place(echo):
    make, reports = echo
    supervisor = make("echo-a", "echo-b")
    first, zygote = list(supervisor.children), zygote_pid(supervisor)
    for child in first:
        reports.of(child.pid)
    os.kill(zygote, signal.SIGKILL)

    def revived() -> bool:
        supervisor.supervise()
        return supervisor.launcher.zygote_pid not in (None, zygote)

    wait_until(revived, 30, interval=0.05, what="a new zygote")
    wait_until(lambda: not alive(zygote), 10, interval=0.05, what="the old zygote reaped")
    # Every child runs on, is still supervised, and none was restarted.
    assert all(child.running() and alive(child.pid) for child in first)
    assert supervisor.restarts == {"echo-a": 0, "echo-b": 0}
    assert supervisor.children == first
    reports.by_pid.clear()
    for child in first:
        assert reports.of(child.pid)["ppid"] == os.getpid()  # still talking, ours
    # Positive control: a child killed now is noticed, and restarted by the new zygote.
    os.kill(first[0].pid, signal.SIGKILL)
    new = restarted(supervisor, "echo-a", 1)
    assert first[0].process.returncode == -signal.SIGKILL
    assert isinstance(new.process, AdoptedProcess)
    assert reports.of(new.pid)["ppid"] == os.getpid()
    assert alive(first[1].pid) and supervisor.restarts["echo-b"] == 0


def test_without_the_zygote_children_are_spawned(echo):
    make, reports = echo
    supervisor = make("echo", JDE_ZYGOTE="0")
    child = supervisor.children[0]
    assert isinstance(child.process, subprocess.Popen) and supervisor.launcher._zygote is None
    assert reports.of(child.pid)["ppid"] == os.getpid()


def memory_of(supervisor: Supervisor) -> tuple[int, bool]:
    """(VmRSS kB, restarted after compiling) of a supervisor's zygote."""
    status = dict(line.split(":", 1) for line in Path(f"/proc/{zygote_pid(supervisor)}/status")
                  .read_text().splitlines())
    return int(status["VmRSS"].split()[0]), supervisor.launcher._zygote.recompiled


def test_a_zygote_that_compiled_kernels_restarts_without_the_compilers_memory(echo, tmp_path):
    make, reports = echo
    cache = str(tmp_path / "numba-cache")  # empty: as on a fresh clone
    # The stack's preload imports the schemas, whose numba kernels then compile.
    fresh = make("echo-fresh", preload=(PRELOAD,), NUMBA_CACHE_DIR=cache)
    reports.of(fresh.children[0].pid)
    fresh_rss, restarted_once = memory_of(fresh)
    assert restarted_once
    # The kernels now come from the cache.
    cached = make("echo-cached", preload=(PRELOAD,), NUMBA_CACHE_DIR=cache)
    reports.of(cached.children[0].pid)
    cached_rss, restarted_again = memory_of(cached)
    assert not restarted_again
    # Without the restart the first zygote held ~120 MB more, copied into every child.
    assert abs(fresh_rss - cached_rss) < 20_000, (fresh_rss, cached_rss)


SUPERVISOR = '''
import json, sys, time
from supervisor.supervision import ProcessSpec, Supervisor
supervisor = Supervisor([ProcessSpec("echo", "echo", tuple(sys.argv[1:3]))], output=None)
supervisor.start()
print(json.dumps([supervisor.launcher._zygote.pid, supervisor.children[0].pid]), flush=True)
time.sleep(600)
'''


@pytest.fixture
def lone_supervisor(echo, tmp_path: Path, router_endpoint: str, robot: str
                    ) -> Iterator[subprocess.Popen[str]]:
    process = subprocess.Popen(
        [sys.executable, "-c", SUPERVISOR, router_endpoint, f"zytest/{robot}/report"],
        cwd=tmp_path, env=dict(os.environ, PYTHONPATH=f"{REPO}{os.pathsep}{tmp_path}"),
        stdout=subprocess.PIPE, text=True)
    try:
        yield process
    finally:
        process.kill()
        process.wait(5)


def test_killing_the_supervisor_kills_the_zygote_and_its_children(echo, lone_supervisor):
    _make, reports = echo
    zygote, child = json.loads(lone_supervisor.stdout.readline())
    try:
        assert reports.of(child)["ppid"] == lone_supervisor.pid
        lone_supervisor.kill()
        wait_until(lambda: not alive(zygote) and not alive(child), 20, interval=0.05,
                   what="the zygote and its child gone with the supervisor")
    finally:
        for pid in (zygote, child):
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
