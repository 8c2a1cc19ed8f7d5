"""``jde up --view --record``: the page is served at the URL ``jde up`` prints, the run is
recorded, and stopping the stack closes a complete recording; ``jde-eval --record-dir``
leaves one recording per scenario."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import urllib.request
from pathlib import Path

import pytest
from mcap.reader import make_reader

from robot_interface.messages import Pose
from schemas.navigation_messages import RunTrace
from tests.conftest import REPO, free_port, wait_until
from tests.test_up import alive, jde_up  # noqa: F401 - the fixture
from viewer.recording import raw_records


def test_up_with_view_and_record_serves_the_page_and_records_the_run(
        jde_up, tmp_path: Path, robot: str) -> None:  # noqa: F811
    port = free_port()
    out = tmp_path / "up.mcap"
    stack = jde_up("--view", "--view-port", str(port), "--record", str(out))
    pids = stack.wait_ready()
    assert {"view", "record"} <= set(pids)
    url = f"http://127.0.0.1:{port}/"
    assert f"live view: {url}" in stack.stdout()
    wait_until(lambda: "serving " + url in stack.stdout(), 30, interval=0.2, what="the view")
    with urllib.request.urlopen(url, timeout=5) as response:
        page = response.read().decode()
    assert '<canvas id="map"' in page and "view.js" in page
    with urllib.request.urlopen(url + "view.js", timeout=5) as response:
        assert b"WebSocket" in response.read()
    wait_until(lambda: "recording robot" in stack.stdout(), 30, interval=0.2,
               what="the recorder")
    wait_until(lambda: "sim t=" in stack.stdout().split("stack ready", 1)[-1], 30,
               interval=0.2, what="a health line with the sim clock after the stack is ready")
    assert stack.interrupt(timeout=30.0) == 0, stack.stderr()
    assert [name for name, pid in pids.items() if alive(pid)] == []
    summary = make_reader(open(out, "rb")).get_summary()  # noqa: SIM115 - complete file
    assert summary is not None and summary.statistics.message_count > 100
    topics = {channel.topic for channel in summary.channels.values()}
    assert {"/map", "/laser", "/tf", f"jde/{robot}/sensors/laser",
            f"jde/{robot}/runtime/tree#reply"} <= topics


@pytest.mark.slow
def test_eval_records_one_file_per_scenario(tmp_path: Path) -> None:
    scenarios = tmp_path / "two.yaml"
    scenarios.write_text(json.dumps({"robot": {"radius": 0.25}, "scenarios": [
        {"name": "east", "map": "small", "start": [1.5, 1.5, 0.0], "goal": [8.0, 4.0],
         "timeout_s": 60},
        {"name": "west", "map": "small", "start": [8.0, 4.0, 3.14], "goal": [2.0, 2.0],
         "timeout_s": 60}]}))
    directory = tmp_path / "runs"
    result = subprocess.run(
        [sys.executable, "-m", "evaluation.evaluate", str(scenarios), "--json",
         str(tmp_path / "out.json"), "--rate", "5", "--record-dir", str(directory)],
        cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO)), capture_output=True, text=True,
        timeout=300)
    assert result.returncode == 0, result.stderr
    records = json.loads((tmp_path / "out.json").read_text())
    assert [r["reached"] for r in records] == [True, True]
    starts = {"east": ((1.5, 1.5), (8.0, 4.0)), "west": ((8.0, 4.0), (2.0, 2.0))}
    for name, (start, goal) in starts.items():
        recorded = list(raw_records(directory / f"{name}.mcap"))
        traces = [RunTrace.decode(r.data) for r in recorded
                  if r.key.endswith("/schema/navigation/trace") and r.kind == "reply"]
        finished = [t for t in traces if t.phase == "arrived" and t.gradient is not None]
        assert finished, f"{name}: no trace of the run in its recording"
        gradient = finished[-1].gradient
        assert (gradient.goal_x, gradient.goal_y) == pytest.approx(goal)  # this run's own
        poses = [Pose.decode(r.data) for r in recorded
                 if r.kind == "sample" and r.key.endswith("/sensors/pose")]
        assert any(abs(p.x - start[0]) < 0.05 and abs(p.y - start[1]) < 0.05 for p in poses)
        assert any(abs(p.x - goal[0]) < 0.5 and abs(p.y - goal[1]) < 0.5 for p in poses)
