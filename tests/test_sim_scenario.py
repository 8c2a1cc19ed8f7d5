"""Scenario files: parsing and every class of error."""

from __future__ import annotations

from pathlib import Path

import pytest

from maps import MAPS_DIR
from simulator.scenario import ScenarioError, load_scenarios

GOOD = """
robot: {radius: 0.3}
scenarios:
  - name: office-remote
    map: office
    start: [2.0, 12.25, 0.0]
    goal: [37.0, 3.0]
    timeout_s: 120
    obstacles:
      - {circle: 0.3, path: [[10, 12], [14, 12]], speed: 0.8, loop: true}
      - {box: [0.6, 0.4], path: [[20, 12], [20, 5]], speed: 0.5, name: cart}
  - name: small-local
    map: local.yaml
    start: [1.5, 1.5, 0]
    goal: [8, 4]
    timeout_s: 60
    success_radius: 0.3
"""


def write(tmp_path: Path, text: str) -> Path:
    (tmp_path / "local.yaml").write_text((MAPS_DIR / "small.yaml").read_text()
                                         .replace("small.pgm", str(MAPS_DIR / "small.pgm")))
    path = tmp_path / "scenarios.yaml"
    path.write_text(text)
    return path


def test_good_file(tmp_path: Path) -> None:
    scenarios = load_scenarios(write(tmp_path, GOOD))
    assert scenarios.robot_radius == 0.3
    remote, local = scenarios.scenarios
    assert remote.name == "office-remote" and remote.map_path == str(MAPS_DIR / "office.yaml")
    assert remote.start == (2.0, 12.25, 0.0) and remote.goal == (37.0, 3.0)
    assert remote.timeout_s == 120.0 and remote.success_radius == 0.5
    circle, box = remote.obstacles
    assert circle.shape == "circle" and circle.size == [0.3] and circle.loop
    assert circle.name == "office-remote-0" and circle.speed == 0.8
    assert box.shape == "box" and box.size == [0.6, 0.4] and box.name == "cart"
    assert box.path == [[20.0, 12.0], [20.0, 5.0]]
    assert local.map_path == str((tmp_path / "local.yaml").resolve())
    assert local.success_radius == 0.3 and local.obstacles == []
    assert scenarios.get("small-local") is local


@pytest.mark.parametrize(("old", "new", "expected"), [
    ("    timeout_s: 120\n", "    timeout_s: 120\n    colour: red\n",
     "scenario 'office-remote': unknown key(s) colour"),
    ("    map: office\n", "", "scenario 'office-remote': missing key 'map'"),
    ("    map: office\n", "    map: nowhere.yaml\n", "scenario 'office-remote': map:"),
    ("start: [2.0, 12.25, 0.0]", "start: [0.1, 0.1, 0.0]", "is inside a wall"),
    ("start: [2.0, 12.25, 0.0]", "start: [-5, 3, 0.0]", "is outside the map"),
    ("start: [2.0, 12.25, 0.0]", "start: [2.0, 12.25]", "start: expected [x, y, theta]"),
    ("goal: [37.0, 3.0]", "goal: here", "goal: expected [x, y]"),
    ("    timeout_s: 120\n", "    timeout_s: soon\n", "timeout_s: expected a positive number"),
    ("speed: 0.8", "speed: fast", "obstacles[0]: speed must be a number"),
    ("{circle: 0.3, path", "{circle: 0.3, box: [1, 1], path", "exactly one of"),
    ("loop: true", "loop: 3", "loop must be true or false"),
    ("robot: {radius: 0.3}", "robot: {radius: 0.3, wheels: 4}", "robot: unknown key(s) wheels"),
    ("  - name: small-local", "  - name: office-remote", "appears twice"),
])
def test_errors_name_scenario_and_key(tmp_path: Path, old: str, new: str, expected: str) -> None:
    assert old in GOOD
    path = write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(ScenarioError) as error:
        load_scenarios(path)
    assert expected in str(error.value) and str(path) in str(error.value)


def test_unreadable_and_empty_files(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenarios(tmp_path / "missing.yaml")
    with pytest.raises(ScenarioError, match="'scenarios' must be a non-empty list"):
        load_scenarios(write(tmp_path, "scenarios: []\n"))
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenarios(write(tmp_path, "scenarios: [\n"))
