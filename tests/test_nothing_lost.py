"""Nothing lost: files are written whole or not at all, jde-eval keeps every finished record
when it is interrupted, and a closed or full output never stalls or kills the stack."""

from __future__ import annotations

import json
import os
import re
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from bringup.composition import SCHEMAS
from jde_runtime.plumbing.files import atomic_path, write_text_atomic
from jde_runtime.transport.zenoh_session import ZenohSettings, make_config
from jde_runtime.wire.codec import pack_array
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import TreeReply
from operator_tools.client import query_one
from schemas import trace as traces
from schemas.navigation_messages import GradientField, RunTrace
from supervisor.supervision import ProcessSpec, Supervisor
from tests.conftest import REPO, free_port, scenario_file, wait_until
from tests.test_up import alive

LINES = 20_000  # about 2 MB of output: 30 times a pipe's buffer


# --- atomic files ---------------------------------------------------------------------------
def test_an_atomic_write_replaces_the_file_whole_or_leaves_it(tmp_path):
    target = tmp_path / "results.json"
    write_text_atomic(target, "[1]\n")
    assert target.read_text() == "[1]\n"
    with pytest.raises(RuntimeError), atomic_path(target) as temporary:
        temporary.write_text("[1, 2")  # half written when the writer fails
        raise RuntimeError("disk full")
    assert target.read_text() == "[1]\n"  # the old content, untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.json"]  # no debris
    write_text_atomic(target, "[1, 2]\n")
    assert json.loads(target.read_text()) == [1, 2]
    assert oct(target.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask() -> int:
    current = os.umask(0)
    os.umask(current)
    return current


def a_trace() -> RunTrace:
    field = np.arange(12, dtype=np.float32).reshape(3, 4)
    gradient = GradientField(goal_id=3, status="ok", width=4, height=3, field=pack_array(field),
                             target=pack_array(field), route=pack_array(np.zeros((2, 2))))
    samples = np.array([[0.0, 0.5, 0.5, 0.1, 0.0]], np.float32)
    return RunTrace(goal_id=3, phase="arrived", controllers=["vff"],
                    samples=pack_array(samples), gradient=gradient)


def test_a_trace_is_written_atomically(tmp_path, monkeypatch):
    path = traces.write_trace(a_trace(), tmp_path, "goal-3")
    assert traces.read_trace(path).goal_id == 3 and path.with_suffix(".png").stat().st_size
    assert sorted(p.name for p in tmp_path.iterdir()) == ["goal-3.npz", "goal-3.png"]

    def broken(path, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN202
        Path(path).write_bytes(b"\x89PNG half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(traces, "render_run_png", broken)
    with pytest.raises(OSError):
        traces.write_trace(a_trace(), tmp_path, "goal-4")
    # The npz of goal 4 is whole; its figure never appeared half written; no debris.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["goal-3.npz", "goal-3.png",
                                                          "goal-4.npz"]
    assert traces.read_trace(tmp_path / "goal-4.npz").goal_id == 3


# --- the supervisor's relay -----------------------------------------------------------------
def chatty_supervisor(tmp_path: Path, output) -> Supervisor:  # noqa: ANN001 - a text stream
    (tmp_path / "chatty.py").write_text(
        "import sys\n"
        f"for i in range({LINES}):\n"
        "    print(f'line {i} ' + 'x' * 90)\n")
    return Supervisor([ProcessSpec("chatty", "chatty")], output=output,
                      log_dir=tmp_path / "logs", cwd=tmp_path,
                      env=dict(os.environ, PYTHONPATH=str(tmp_path)))


def closed_pipe():  # noqa: ANN201
    read, write = os.pipe()
    os.close(read)
    return os.fdopen(write, "w"), None


def full_pipe(blocking: bool):  # noqa: ANN201
    read, write = os.pipe()
    os.set_blocking(write, blocking)
    return os.fdopen(write, "w"), read  # nobody reads ``read`` during the test


@pytest.mark.filterwarnings("error::pytest.PytestUnhandledThreadExceptionWarning")
@pytest.mark.parametrize("make", [closed_pipe, lambda: full_pipe(True),
                                  lambda: full_pipe(False)],
                         ids=["closed (EPIPE)", "full, blocking", "full, non-blocking (EAGAIN)"])
def test_a_closed_or_full_output_never_blocks_a_child(tmp_path, make):
    output, read_end = make()
    supervisor = chatty_supervisor(tmp_path, output)
    try:
        supervisor.start()
        child = supervisor.children[0]
        # The child writes 2 MB and exits: only possible if its pipe is drained throughout.
        assert child.process.wait(30) == 0
        for _ in range(100):  # the supervisor's own lines never block either
            supervisor.say("still here")
        child.reader.join(10)
        assert not child.reader.is_alive()
        logged = (tmp_path / "logs" / "chatty.log").read_text().splitlines()
        assert len(logged) == LINES and logged[-1].startswith(f"line {LINES - 1} ")
        sink = supervisor._sinks[id(output)]
        assert sink.broken if read_end is None else sink.dropped > 0
    finally:
        supervisor.stop()
        if read_end is not None:
            os.close(read_end)  # a blocked writer thread gets EPIPE and ends
        supervisor.close_output(timeout=2.0)


@pytest.mark.slow  # a whole stack (about 15 s); the relay tests above cover the mechanism fast
def test_jde_up_survives_a_closed_stdout(tmp_path, robot):
    router = f"tcp/127.0.0.1:{free_port()}"
    logs = tmp_path / "logs"
    with open(tmp_path / "up.err", "wb") as err:
        up = subprocess.Popen(
            [sys.executable, "-m", "bringup.up", "up", "--map", "small", "--rate", "5",
             "--router", router, "--robot", robot, "--health-period", "0.5", "--log-dir",
             str(logs)], cwd=tmp_path, env=dict(os.environ, PYTHONPATH=str(REPO)),
            stdout=subprocess.PIPE, stderr=err, start_new_session=True)
    pids: dict[str, int] = {}
    try:
        seen = b""
        deadline = time.monotonic() + 90
        while b"stack ready" not in seen:
            assert time.monotonic() < deadline and up.poll() is None, seen[-2000:]
            if select.select([up.stdout], [], [], 0.5)[0]:
                seen += os.read(up.stdout.fileno(), 65536)
        started = re.search(rb"started (.*)", seen).group(1).decode()
        pids = {name: int(pid) for name, pid in re.findall(r"([\w-]+) \(pid (\d+)\)", started)}
        up.stdout.close()  # the terminal goes away: every later line meets a closed pipe
        sim_log = logs / "sim.log"
        size = sim_log.stat().st_size
        time.sleep(3.0)  # six health lines and the children's output hit the closed stdout
        assert up.poll() is None, (tmp_path / "up.err").read_text()
        assert all(alive(pid) for pid in pids.values()), pids
        with zenoh.open(make_config(ZenohSettings(router=router))) as session:
            tree = query_one(session, Keys(robot).runtime_tree, TreeReply, timeout=5.0)
        assert tree is not None and {s.name for s in tree.schemas if s.alive} == set(SCHEMAS)
        # The children's output still reaches their log files.
        os.kill(up.pid, signal.SIGINT)
        assert up.wait(30) == 0, (tmp_path / "up.err").read_text()
        assert sim_log.stat().st_size > size
        errors = (tmp_path / "up.err").read_text()
        assert "Traceback" not in errors and "Exception ignored" not in errors, errors
        assert [name for name, pid in pids.items() if alive(pid)] == []
    finally:
        if up.poll() is None:
            up.kill()
            up.wait(5)
        for pid in pids.values():
            if alive(pid):
                os.kill(pid, signal.SIGKILL)


# --- jde-eval interrupted -------------------------------------------------------------------
THREE = scenario_file(("first", "small", [1.5, 1.5, 0.0], [3.5, 1.5], 30),
                      ("second", "small", [1.5, 1.5, 0.0], [8.5, 6.5], 120),
                      ("third", "small", [1.5, 1.5, 0.0], [4.0, 3.0], 30))


@pytest.mark.slow
def test_an_interrupted_evaluation_keeps_its_finished_records(tmp_path):
    scenarios, out = tmp_path / "three.yaml", tmp_path / "out" / "results.json"
    scenarios.write_text(THREE)
    err_path = tmp_path / "eval.err"
    with open(err_path, "wb") as err:
        evaluation = subprocess.Popen(
            [sys.executable, "-m", "evaluation.evaluate", str(scenarios), "--json", str(out),
             "--rate", "1"], cwd=tmp_path, env=dict(os.environ, PYTHONPATH=str(REPO)),
            stdout=subprocess.DEVNULL, stderr=err)
    try:
        wait_until(lambda: "[1/3] first" in err_path.read_text() or evaluation.poll() is not None,
                   180, interval=0.2, what="the first scenario to finish")
        assert evaluation.poll() is None, err_path.read_text()
        # Written after the first scenario already, whole.
        assert [r["name"] for r in json.loads(out.read_text())] == ["first"]
        time.sleep(2.0)  # well inside the second run (about 10 s of driving at rate 1)
        evaluation.send_signal(signal.SIGINT)
        assert evaluation.wait(60) == 130
    finally:
        if evaluation.poll() is None:
            evaluation.kill()
            evaluation.wait(5)
    records = json.loads(out.read_text())
    assert [r["name"] for r in records] == ["first"] and records[0]["reached"], records
    lines = err_path.read_text().strip().splitlines()
    assert lines[-1] == (f"jde-eval: interrupted during scenario 2/3; kept 1 finished "
                         f"record(s) in {out}"), lines[-3:]
    assert sorted(p.name for p in out.parent.iterdir()) == ["results.json"]  # no debris
