"""Schemas on other hosts: two network namespaces joined by a veth pair stand for two machines.

Namespace A holds the runtime (hosting the Zenoh router on A's veth address), the simulator
and the other schemas; namespace B holds VFF alone, a client of the router across the veth
link. The robot must still reach its goal with VFF — in B — driving. Needs root and
``ip netns``; the namespaces, the veth pair and every process are removed afterwards. The
only addresses used are the two ends of this test's own veth pair.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from bringup.composition import StackOptions, stack_specs
from schemas import SCHEMAS
from tests.conftest import show_logs_if_failed, stop_processes

REPO = Path(__file__).resolve().parents[1]
HEALTH = REPO / "docker" / "healthcheck.py"  # exit 0 when a liveliness token is seen
PORT = 7447  # fresh namespaces: nothing else listens there
RATE = 5.0  # sim seconds per wall second
GOAL = (20.0, 3.0)  # m, office map: from the east-west corridor into the north-south one
# A security rectangle wider than the corridor keeps VFF READY, so it drives (it has priority).
# VFF's rectangle widened to 1.5 m either side and ahead, every echo counting (the paper's
# VFF): the corridor's walls keep it READY, so it drives from across the link.
VFF_PARAMS = ["security_side_margin=1.25", "security_front_reach=1.25",
              "security_front_min_reach=1.25", "ignore_mapped=false"]
GOAL_TIMEOUT_S = 150.0  # s wall
STARTUP_S = 90.0  # s wall: numba kernels may compile on a first run

pytestmark = [pytest.mark.netns, pytest.mark.slow]


def _run(*command: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(command, capture_output=True, text=True, timeout=20, check=False)


def _netns_unavailable() -> str | None:
    """Why this machine cannot run the test, or None."""
    if os.geteuid() != 0:
        return "needs root (ip netns, veth)"
    if shutil.which("ip") is None:
        return "needs iproute2 (`ip`)"
    probe = f"jdeprobe{os.getpid()}"
    created = _run("ip", "netns", "add", probe)
    if created.returncode != 0:
        return f"`ip netns add` does not work here: {created.stderr.strip()}"
    _run("ip", "netns", "del", probe)
    return None


@dataclass(frozen=True)
class Link:
    """Two namespaces and the addresses of their veth ends."""

    a: str
    b: str
    address_a: str
    address_b: str

    @property
    def endpoint(self) -> str:
        return f"tcp/{self.address_a}:{PORT}"


def _check(*command: str) -> None:
    result = _run(*command)
    if result.returncode != 0:
        raise RuntimeError(f"{' '.join(command)}: {result.stderr.strip()}")


@pytest.fixture
def link() -> Iterator[Link]:
    reason = _netns_unavailable()
    if reason:
        pytest.skip(reason)
    tag = f"{os.getpid() % 100000}"
    subnet = f"10.213.{os.getpid() % 250}"
    link = Link(f"jdeA{tag}", f"jdeB{tag}", f"{subnet}.1", f"{subnet}.2")
    try:
        _check("ip", "netns", "add", link.a)
        _check("ip", "netns", "add", link.b)
        # Created inside A with its peer inside B: the pair never exists in the host's namespace.
        _check("ip", "-n", link.a, "link", "add", "jdeva", "type", "veth",
               "peer", "name", "jdevb", "netns", link.b)
        _check("ip", "-n", link.a, "addr", "add", f"{link.address_a}/30", "dev", "jdeva")
        _check("ip", "-n", link.b, "addr", "add", f"{link.address_b}/30", "dev", "jdevb")
        for namespace, device in ((link.a, "jdeva"), (link.b, "jdevb")):
            _check("ip", "-n", namespace, "link", "set", "lo", "up")
            _check("ip", "-n", namespace, "link", "set", device, "up")
        yield link
    finally:
        for namespace in (link.a, link.b):
            _kill_namespace_processes(namespace)
            _run("ip", "netns", "del", namespace)


def _kill_namespace_processes(namespace: str) -> None:
    """Last resort: whatever still runs in one of our namespaces was started by this test."""
    listed = _run("ip", "netns", "pids", namespace)
    for pid in listed.stdout.split():
        with contextlib.suppress(ProcessLookupError, ValueError):
            os.kill(int(pid), signal.SIGKILL)


class NamespacedProcesses:
    """``python -m MODULE ...`` children inside a namespace; all stopped by :meth:`stop_all`."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.started: list[tuple[str, subprocess.Popen[bytes]]] = []

    def start(self, namespace: str, label: str, module: str,
              *args: str) -> subprocess.Popen[bytes]:
        env = dict(os.environ, PYTHONPATH=str(REPO), PYTHONUNBUFFERED="1", JDE_INSECURE="1")
        with open(self.log_dir / f"{label}.log", "ab") as log:
            process = subprocess.Popen(
                ["ip", "netns", "exec", namespace, sys.executable, "-m", module, *args],
                cwd=self.log_dir, env=env, stdout=log, stderr=subprocess.STDOUT)
        self.started.append((label, process))
        return process

    def run(self, namespace: str, label: str, *python_args: str,
            timeout: float) -> subprocess.CompletedProcess[str]:
        """Run ``python PYTHON_ARGS`` to completion inside ``namespace`` (bounded)."""
        env = dict(os.environ, PYTHONPATH=str(REPO), PYTHONUNBUFFERED="1", JDE_INSECURE="1")
        result = subprocess.run(
            ["ip", "netns", "exec", namespace, sys.executable, *python_args],
            cwd=self.log_dir, env=env, capture_output=True, text=True, timeout=timeout,
            check=False)
        (self.log_dir / f"{label}.log").write_text(result.stdout + result.stderr)
        return result

    def logs(self) -> str:
        return "".join(f"\n----- {path.stem} -----\n{path.read_text(errors='replace')[-3000:]}"
                       for path in sorted(self.log_dir.glob("*.log")))

    def stop_all(self) -> None:
        stop_processes([process for _, process in self.started])


@pytest.fixture
def children(tmp_path: Path, request: pytest.FixtureRequest) -> Iterator[NamespacedProcesses]:
    procs = NamespacedProcesses(tmp_path)
    try:
        yield procs
    finally:
        procs.stop_all()
        show_logs_if_failed(request, procs.logs)


def _start(children: NamespacedProcesses, namespace: str, options: StackOptions,
           skip: tuple[str, ...] = ()) -> None:
    for spec in stack_specs(options):
        if spec.name not in skip:
            children.start(namespace, spec.name, spec.module, *spec.args)


def _start_split_stack(children: NamespacedProcesses, link: Link, robot: str, rate: float,
                       traces: Path) -> None:
    """Everything in A but VFF, which runs in B (and drives: its rectangle is widened); until
    every process is seen alive from A."""
    common = dict(router=link.endpoint, robot=robot, rate=rate)
    _start(children, link.a, StackOptions(
        **common, schemas=tuple(name for name in SCHEMAS if name != "vff"),
        schema_params={"navigation": [f"trace_dir={traces}"]}))
    _start(children, link.b, StackOptions(**common, sim=False, schemas=("vff",),
                                          schema_params={"vff": VFF_PARAMS}),
           skip=("runtime",))
    _wait_alive(children, link.a, link, robot, "runtime")
    _wait_alive(children, link.a, link, robot, "sim")
    for schema in SCHEMAS:
        _wait_alive(children, link.a, link, robot, "schema", schema)
    time.sleep(1.0)  # the runtime asks each new schema to describe itself


def _wait_alive(children: NamespacedProcesses, namespace: str, link: Link, robot: str,
                *what: str, timeout: float = STARTUP_S) -> None:
    """Until the liveliness token of ``what`` (e.g. "sim", "schema vff") is seen from
    ``namespace`` through the router."""
    deadline = time.monotonic() + timeout
    while True:
        probe = children.run(namespace, "probe", str(HEALTH), *what,
                             "--router", link.endpoint, "--robot", robot, timeout=30.0)
        if probe.returncode == 0:
            return
        assert time.monotonic() < deadline, \
            f"{' '.join(what)} not seen from {namespace}: {probe.stderr.strip()}"
        time.sleep(0.5)


def test_liveliness_crosses_the_link(link: Link, children: NamespacedProcesses) -> None:
    """The plumbing alone: a client in B sees the simulator of A through A's router."""
    robot = f"n{os.getpid()}"
    _start(children, link.a, StackOptions(router=link.endpoint, robot=robot, rate=RATE,
                                          schemas=()))
    _wait_alive(children, link.b, link, robot, "sim")
    # And B cannot see a robot that does not exist: the probe really asks across the link.
    absent = children.run(link.b, "absent", str(HEALTH), "sim",
                          "--router", link.endpoint, "--robot", f"{robot}x", timeout=30.0)
    assert absent.returncode == 1


def test_vff_in_another_namespace_drives_to_the_goal(link: Link,
                                                     children: NamespacedProcesses,
                                                     tmp_path: Path) -> None:
    robot = f"n{os.getpid()}"
    traces = tmp_path / "traces"
    _start_split_stack(children, link, robot, RATE, traces)

    result = children.run(link.a, "ctl", "-m", "operator_tools.ctl", "goal", str(GOAL[0]),
                          str(GOAL[1]),
                          "--wait", "--timeout", str(GOAL_TIMEOUT_S),
                          "--router", link.endpoint, "--robot", robot,
                          timeout=GOAL_TIMEOUT_S + 60.0)
    assert result.returncode == 0, f"goal not reached: {result.stderr.strip()}"

    # Navigation writes the run's trace when it ends: the poses say who drove.
    deadline = time.monotonic() + 30.0
    while not list(traces.glob("*.npz")):
        assert time.monotonic() < deadline, "Navigation wrote no trace"
        time.sleep(0.2)
    time.sleep(0.5)  # the file is complete once written; leave the writer time to close it
    trace = np.load(sorted(traces.glob("*.npz"))[-1])
    assert str(trace["phase"]) == "arrived"
    controllers = [str(name) for name in trace["controllers"]]
    assert "vff" in controllers, f"VFF never drove; controllers {controllers}"
    driven_by = trace["samples"][:, 4].astype(int)
    vff_share = float(np.mean(driven_by == controllers.index("vff")))
    assert vff_share > 0.2, f"VFF drove only {vff_share:.0%} of the run"


def _cut(link: Link, seconds: float) -> None:
    """Partition B from A for ``seconds`` (B's end of the link down), then heal it."""
    _check("ip", "-n", link.b, "link", "set", "jdevb", "down")
    try:
        time.sleep(seconds)
    finally:
        _check("ip", "-n", link.b, "link", "set", "jdevb", "up")


@pytest.mark.parametrize("cut_s", [2.0, 6.0], ids=["shorter-than-lease", "longer-than-lease"])
def test_a_healed_partition_resumes_the_run(link: Link, children: NamespacedProcesses,
                                            tmp_path: Path, cut_s: float) -> None:
    """VFF (in B, driving) is cut off mid-run. Shorter than the 3 s lease it stays alive; longer,
    the runtime sees it dead and the robot is held still (Navigation requires it) until it is
    back. Either way the healed run goes on to the goal; stale commands never drive."""
    robot = f"p{os.getpid()}"
    _start_split_stack(children, link, robot, RATE / 2, tmp_path / "traces")
    # The namespaces stand for two machines of one private network, without credentials.
    env = dict(os.environ, PYTHONPATH=str(REPO), JDE_INSECURE="1")
    ctl = subprocess.Popen(
        ["ip", "netns", "exec", link.a, sys.executable, "-m", "operator_tools.ctl", "goal",
         str(GOAL[0]), str(GOAL[1]), "--wait", "--timeout", str(GOAL_TIMEOUT_S),
         "--router", link.endpoint, "--robot", robot],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(6.0)  # into the run: planned, VFF driving
        assert ctl.poll() is None, ctl.communicate()
        _cut(link, cut_s)
        out, err = ctl.communicate(timeout=GOAL_TIMEOUT_S + 60.0)
    finally:
        if ctl.poll() is None:
            ctl.kill()
            ctl.wait(5)
    assert ctl.returncode == 0, out + err
    runtime_log = (tmp_path / "runtime.log").read_text(errors="replace")
    if cut_s > 3.0:  # past the lease: VFF was dead for the runtime, then came back
        assert "schema vff is gone" in runtime_log
        assert "held still: navigation requires vff" in runtime_log
    else:
        assert "schema vff is gone" not in runtime_log
