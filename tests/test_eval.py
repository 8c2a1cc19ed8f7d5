"""jde-eval: clear errors for bad scenario files (nothing started), the run figures, and a
tiny scenario end to end on the full stack."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys

import pytest

from evaluation import evaluate
from evaluation import records as eval_records
from evaluation.stack_evaluation import RunFollower
from jde_runtime.security.credentials import create
from jde_runtime.wire.runtime_messages import Clock
from navigation.run_metrics import RunMetrics
from operator_tools.goal_follower import new_goal
from robot_interface.messages import Pose
from simulator.scenario import load_scenarios
from supervisor.supervision import Supervisor
from tests.conftest import DOOR, REPO, scenario_file

FIELDS = {"name", "band", "reached", "reason", "time_s", "path_length_m", "collisions",
          "collisions_standing",
          "min_clearance_m", "mean_speed", "peak_speed", "vff_fraction", "route_length_m",
          "score", "spl"}
GOOD = scenario_file(DOOR)


@pytest.mark.parametrize("text, words", [
    (GOOD.replace("timeout_s: 60", "timeout_s: 60\n    colour: red"), ["'door'", "colour"]),
    (GOOD.replace("map: small", "map: nowhere.yaml"), ["'door'", "nowhere.yaml"]),
    (GOOD.replace("[1.5, 1.5, 0.0]", "[3.0, 5.5, 0.0]"), ["'door'", "inside a wall"]),
    (GOOD.replace("[8.5, 6.5]", "[8.5]"), ["'door'", "goal"]),
    ("scenarios: [", ["not valid YAML"]),
])
def test_bad_scenario_files_are_one_line_errors_and_start_nothing(text, words, tmp_path,
                                                                  capsys, monkeypatch):
    def no_start(self):  # noqa: ANN001
        raise AssertionError("the stack was started for a bad scenario file")

    monkeypatch.setattr(Supervisor, "start", no_start)
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert evaluate.main([str(path), "--json", str(tmp_path / "out.json")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jde-eval: error:"), lines
    assert all(word in lines[0] for word in words), lines[0]
    assert not (tmp_path / "out.json").exists()


def test_unknown_scenario_selected(tmp_path, capsys):
    path = tmp_path / "good.yaml"
    path.write_text(GOOD)
    assert evaluate.main([str(path), "--json", str(tmp_path / "o.json"), "--only", "x"]) == 2
    assert "no scenario named 'x'" in capsys.readouterr().err


def test_run_metrics():
    metrics = RunMetrics()
    # 1 m/s along x for 4 s sampled at 1 Hz: follow-gradient, vff, vff, then the runtime's stop.
    for stamp, controller in enumerate(["follow-gradient", "vff", "vff", "runtime", "runtime"]):
        metrics.add_pose(float(stamp), float(stamp), 0.0, 1.0 if stamp < 4 else 0.0,
                         controller, collisions=1 if stamp >= 2 else 0)
    metrics.add_pose(1.5, 99.0, 99.0, 50.0, "vff", 0)  # out of order: ignored
    for clearance in (1.75, 0.5, 0.75):
        metrics.add_clearance(clearance)
    summary = metrics.summary(time_s=4.0)
    assert summary["path_length_m"] == pytest.approx(4.0)
    assert summary["vff_fraction"] == pytest.approx(2 / 3, abs=1e-3)  # 2 of the 3 driven seconds
    assert summary["min_clearance_m"] == pytest.approx(0.5)
    assert summary["mean_speed"] == pytest.approx(1.0)
    assert summary["peak_speed"] == pytest.approx(1.0)
    assert summary["collisions"] == 1
    assert metrics.position == (4.0, 0.0)
    empty = RunMetrics().summary(0.0)
    assert empty["min_clearance_m"] is None and empty["vff_fraction"] == 0.0


def test_record_score_and_spl(tmp_path):
    path = tmp_path / "good.yaml"
    path.write_text(GOOD + "    optimal_time_s: 4.0\n")
    [scenario] = load_scenarios(path).scenarios
    metrics = RunMetrics()
    for stamp in range(11):  # 10 m straight in 10 s
        metrics.add_pose(float(stamp), float(stamp), 0.0, 1.0, "follow-gradient", 0)
    record = eval_records.record(scenario, metrics, True, "", 10.0, route_m=8.0)
    assert set(record) == FIELDS
    assert record["score"] == pytest.approx(4.0 / 10.0)  # the scenario's optimal time
    assert record["spl"] == pytest.approx(0.8) and record["route_length_m"] == 8.0
    no_key = dataclasses.replace(scenario, optimal_time_s=None)
    assert eval_records.record(no_key, metrics, True, "", 10.0, 8.0)["score"] == pytest.approx(
        (8.0 / 2.0) / 10.0)  # the route at 2 m/s
    assert eval_records.record(scenario, metrics, False, "stuck", 10.0, 8.0)["score"] == 0.0
    metrics.add_pose(11.0, 11.0, 0.0, 1.0, "follow-gradient", collisions=1)
    touched = eval_records.record(scenario, metrics, True, "", 11.0, 8.0)
    assert touched["score"] == 0.0 and touched["spl"] == 0.0  # reached, but not a success


def test_a_simulator_restarted_during_a_run_ends_it_with_that_reason(tmp_path):
    path = tmp_path / "good.yaml"
    path.write_text(GOOD)
    [scenario] = load_scenarios(path).scenarios

    def follower() -> RunFollower:
        run = RunFollower(scenario, run=2, metrics=RunMetrics())
        run.follow(new_goal(*scenario.goal))
        run.feed("clock", Clock(stamp=0.0, run=1))  # the previous run's last clock
        run.feed("clock", Clock(stamp=0.1, run=2))
        run.feed("pose", Pose(stamp=0.1, x=1.0, y=0.0, controller="follow-gradient"))
        return run

    reset = follower()  # positive control: the next run (a reset) ends nothing by itself
    reset.feed("clock", Clock(stamp=0.0, run=3))
    assert reset.outcome is None
    restarted = follower()  # the simulator process again: its runs from 0, its robot at start
    restarted.feed("clock", Clock(stamp=0.0, run=0))
    restarted.feed("pose", Pose(stamp=0.0, x=9.0, y=9.0, controller="follow-gradient"))
    assert restarted.outcome == "simulator_restarted"
    assert restarted.verdict() == (False, "simulator_restarted")
    assert restarted.metrics.position == (1.0, 0.0)  # the teleported pose is not taken


@pytest.mark.slow
@pytest.mark.parametrize("secure", [False, True])
def test_tiny_scenario_end_to_end(tmp_path, secure):
    secrets = ["--secrets", str(tmp_path / "secrets")] if secure else []
    if secure:  # every process under its own role, jde-eval as the evaluator
        create(tmp_path / "secrets")
    scenarios = tmp_path / "tiny.yaml"
    scenarios.write_text(scenario_file(DOOR, ("in-the-box", "small", [1.5, 1.5, 0.0], [3.0, 5.5],
                                              20)))
    out, figures = tmp_path / "out.json", tmp_path / "figures"
    result = subprocess.run(
        [sys.executable, "-m", "evaluation.evaluate", str(scenarios), "--json", str(out),
         "--rate", "10", "--png-dir", str(figures), *secrets], cwd=tmp_path,
        env=dict(os.environ, PYTHONPATH=str(REPO)), capture_output=True, text=True,
        timeout=240)
    assert result.returncode == 0, result.stderr[-3000:]
    records = json.loads(out.read_text())
    assert [r["name"] for r in records] == ["door", "in-the-box"]
    for record in records:
        assert set(record) == FIELDS
    door, box = records
    assert door["reached"] is True and door["reason"] == ""
    # The route through the door is 8.9 m long; the robot cannot do it in less.
    assert 8.5 < door["path_length_m"] < 20.0
    assert 0 < door["time_s"] < 60 and door["mean_speed"] > 0
    assert 0 < door["peak_speed"] <= 2.0
    assert door["collisions"] == 0
    assert 8.5 < door["route_length_m"] <= door["path_length_m"] + 0.5
    assert 0.0 < door["score"] <= 0.5 and 0.5 < door["spl"] <= 1.0
    # The route through the door is open: Follow-Gradient drives most of it.
    assert door["vff_fraction"] < 0.5
    assert math.isfinite(door["min_clearance_m"]) and door["min_clearance_m"] < 1.0
    assert box["reached"] is False and box["reason"] == "goal_in_obstacle"
    assert box["path_length_m"] < 0.3  # refused: the robot did not move
    assert box["score"] == 0.0 and box["spl"] == 0.0 and box["route_length_m"] == 0.0
    assert (figures / "door.png").read_bytes()[:4] == b"\x89PNG"
    assert "1/2 scenarios reached" in result.stderr


def test_summary_per_band_counts_near_misses_and_standing_contacts():
    from evaluation.records import format_summary, summarize

    def item(band, reached, collisions, clearance, time_s=10.0, score=0.3, standing=0):
        return {"band": band, "reached": reached, "collisions": collisions,
                "collisions_standing": standing, "min_clearance_m": clearance,
                "time_s": time_s, "score": score}

    records = [item("easy", True, 0, 0.20), item("easy", True, 0, 0.03, time_s=20.0),
               item("hard", True, 2, -0.01, score=0.0, standing=1),
               item("hard", False, 0, None, score=0.0)]
    easy, hard = summarize(records, clearance_m=0.05)
    assert (easy["band"], easy["n"], easy["success"], easy["clean"]) == ("easy", 2, 2, 1)
    assert easy["near_misses"] == 1 and easy["mean_time_s"] == pytest.approx(15.0)
    assert easy["least_clearance_m"] == pytest.approx(0.03)
    assert (hard["reached"], hard["success"], hard["runs_with_contact"]) == (1, 0, 1)
    assert hard["contacts"] == 2 and hard["contacts_standing"] == 1
    assert hard["near_misses"] == 1 and math.isnan(hard["mean_time_s"])
    assert "easy" in format_summary([easy, hard], 0.05)


def test_a_contact_while_standing_is_counted_apart():
    metrics = RunMetrics()
    metrics.add_pose(0.0, 0.0, 0.0, 1.0, "vff", 0)
    metrics.add_pose(0.1, 0.1, 0.0, 1.0, "vff", 1)  # driving into it
    metrics.add_pose(0.2, 0.1, 0.0, 0.0, "give-way", 1)
    metrics.add_pose(0.3, 0.1, 0.0, 0.0, "give-way", 2)  # hit while standing
    summary = metrics.summary(0.3)
    assert summary["collisions"] == 2 and summary["collisions_standing"] == 1
    metrics.add_pose(0.4, 0.1, 0.0, 0.0, "vff", 2, w=1.0)
    metrics.add_pose(0.5, 0.1, 0.0, 0.0, "vff", 3, w=1.0)  # turning in place into it
    metrics.add_pose(0.6, 0.1, 0.0, 0.0, "vff", 3, w=0.0)
    metrics.add_pose(0.7, 0.1, 0.0, 0.0, "vff", 4, w=0.0)  # still again: hit standing
    summary = metrics.summary(0.7)
    assert summary["collisions"] == 4 and summary["collisions_standing"] == 2
