"""Lockstep on the real multi-process stack: a hung schema does not freeze the world; jde-eval
in lockstep agrees with a real-time run and gives the same records every time, on one stack,
on two side by side and on a Dask LocalCluster."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import zenoh

from evaluation import evaluate
from harness.stack import StackClient
from harness.up_process import Up
from jde_runtime.transport.zenoh_session import ZenohSettings, make_config
from tests.conftest import DOOR, REPO, scenario_file, wait_until

SCENARIOS = scenario_file(DOOR, ("door-back", "small", [8.5, 6.5, 3.1416], [1.5, 1.5], 60))
CORRIDOR = scenario_file(("corridor", "office", [2.0, 12.25, 0.0], [26.0, 12.25], 90))


def run_eval(tmp_path: Path, name: str, *args: str, timeout: float = 400.0,
             text: str = SCENARIOS) -> list[dict]:
    scenarios = tmp_path / f"{name}.yaml"
    scenarios.write_text(text)
    out = tmp_path / f"{name}.json"
    result = subprocess.run(
        [sys.executable, "-m", "evaluation.evaluate", str(scenarios), "--json", str(out), *args],
        cwd=tmp_path, env=dict(os.environ, PYTHONPATH=str(REPO)), capture_output=True,
        text=True, timeout=timeout)
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads(out.read_text())


def test_records_are_written_in_scenario_order_as_they_arrive(tmp_path):
    scenarios = [type("S", (), {"name": name})() for name in ("a", "b", "c")]
    path = tmp_path / "out.json"
    results = evaluate.Results(str(path), scenarios)
    results.add(2, {"name": "c"})
    assert json.loads(path.read_text()) == [{"name": "c"}]
    results.add(0, {"name": "a"})
    assert [r["name"] for r in json.loads(path.read_text())] == ["a", "c"]


def test_bad_pool_arguments_are_one_line_errors(tmp_path, capsys):
    path = tmp_path / "s.yaml"
    path.write_text(SCENARIOS)
    out = str(tmp_path / "o.json")
    with pytest.raises(SystemExit) as stopped:
        evaluate.main([str(path), "--json", out, "--workers", "0"])
    assert stopped.value.code == 2
    assert evaluate.main([str(path), "--json", out, "--workers", "2",
                          "--router", "tcp/127.0.0.1:7447"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2, lines
    assert "--workers" in lines[0] and "must be >= 1" in lines[0]
    assert lines[1].startswith("jde-eval: error: --router") and "--workers" in lines[1]


def test_a_hung_schema_goes_stale_and_the_world_goes_on(tmp_path, robot):
    params = tmp_path / "params.yaml"
    params.write_text("runtime:\n  lockstep_wait_s: 1.0\n")
    up = Up(tmp_path, robot, "--lockstep", "--params", str(params), map_name="small",
            rate=0.0)
    try:
        up.wait_ready()
        with zenoh.open(make_config(ZenohSettings(router=up.router))) as session, \
                StackClient(session, robot) as client:
            client.wait_ready()
            client.reset((1.5, 1.5, 0.0))
            goal_id = client.send_goal(8.5, 6.5)
            wait_until(lambda: (s := client.status(goal_id)) and s.phase == "driving", 60,
                       interval=0.05, what="driving")
            pid = up.pids()["vff"]
            os.kill(pid, signal.SIGSTOP)
            try:
                # Asked and silent for lockstep_wait_s: STALE, and the robot is held ...
                tree = wait_until(lambda: (t := client.tree()) and t.motors_held and t, 15,
                                  interval=0.05, what="vff STALE, the motors held")
                assert {s.name: s.stale for s in tree.schemas}["vff"]
                # ... while the world goes on without it.
                before = client.last_pose().stamp
                time.sleep(0.5)
                assert client.last_pose().stamp > before + 0.2
            finally:
                os.kill(pid, signal.SIGCONT)
            wait_until(lambda: (t := client.tree()) and not t.motors_held, 15,
                       interval=0.1, what="vff fresh again")
            status = client.wait_outcome(goal_id, timeout=90)
            assert status.phase == "arrived", status
    finally:
        up.kill_everything()
    assert "is STALE: no iteration within 1 s wall (lockstep)" in up.stdout()


@pytest.mark.slow
def test_lockstep_agrees_with_real_time(tmp_path):
    """The same scenario at rate 1 (no lockstep: the clock runs whatever the schemas do) and in
    lockstep: same outcome, time and path within 2 %. (A run whose real-time outcome itself
    varies by more, e.g. the door's, where VFF takes over or not by a few ms, cannot show it:
    24 m of corridor, Follow-Gradient all along.)"""
    real_time = run_eval(tmp_path, "rate1", "--no-lockstep", "--rate", "1", text=CORRIDOR)
    lockstep = run_eval(tmp_path, "lockstep", text=CORRIDOR)
    for record in real_time + lockstep:
        assert record["reached"] is True and record["collisions"] == 0, record
    (slow,), (fast,) = real_time, lockstep
    assert fast["time_s"] == pytest.approx(slow["time_s"], rel=0.02)
    assert fast["path_length_m"] == pytest.approx(slow["path_length_m"], rel=0.02)


@pytest.mark.slow
def test_lockstep_records_are_the_same_every_time_on_any_number_of_stacks(tmp_path):
    first = run_eval(tmp_path, "one")
    assert [r["name"] for r in first] == ["door", "door-back"]
    assert all(r["reached"] for r in first), first
    assert run_eval(tmp_path, "again") == first
    assert run_eval(tmp_path, "two", "--workers", "2") == first
    assert run_eval(tmp_path, "dask", "--dask", "local", "--workers", "2") == first
