"""Scenario files: batches of (map, start, goal, moving obstacles) runs, fully validated.

```yaml
robot: {radius: 0.22, max_speed: 2.0}  # optional: the robot for the whole stack (keys of the
                                       # robot: parameter section, jde_runtime/config/robot_body.py)
scenarios:
  - name: office-remote
    map: office.yaml             # relative to this file, or a shipped map name
    known_map: arena.yaml        # optional: the map the planner is given (default: map, the
                                 #   world's); the world's obstacles beyond it are seen only
                                 #   by the laser (BARN's no-prior-map protocol)
    band: easy                   # optional label: jde-eval's summary groups records by it
    start: [x, y, theta]         # m, m, rad
    goal: [x, y]                 # m
    timeout_s: 120               # s, sim time
    success_radius: 0.5          # optional, m
    optimal_time_s: 6.8          # optional, s: the score's optimal time (default: the
                                 #   reference route at 2 m/s)
    obstacles:                   # optional moving obstacles
      - {circle: 0.3, path: [[x, y], [x, y]], speed: 0.8, loop: true}
      - {box: [0.6, 0.4], path: [[x, y], [x, y]], speed: 0.5, name: cart}
```
Every error names the file, the scenario and the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from jde_runtime.config.params import node_params
from jde_runtime.config.robot_body import ROBOT_NODE, RobotSpec
from maps import MapError, OccupancyMap, load_map, resolve_map_path
from maps.loader import read_yaml
from simulator.sim_messages import MoverSpec

DEFAULT_SUCCESS_RADIUS = 0.5  # m
_TOP_KEYS = {"robot", "scenarios"}
_ROBOT_KEYS = set(RobotSpec.keys())
_SCENARIO_KEYS = {"name", "map", "start", "goal", "timeout_s", "success_radius", "obstacles",
                  "optimal_time_s", "known_map", "band"}
_OBSTACLE_KEYS = {"circle", "box", "path", "speed", "loop", "name"}


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the scenario and the key."""


@dataclass(frozen=True)
class Scenario:
    name: str
    map_path: str  # resolved YAML path of the map
    start: tuple[float, float, float]  # m, m, rad
    goal: tuple[float, float]  # m
    timeout_s: float  # s, sim time
    success_radius: float = DEFAULT_SUCCESS_RADIUS  # m
    obstacles: list[MoverSpec] = field(default_factory=list)
    optimal_time_s: float | None = None  # s, for the score (None: route / 2 m/s)
    known_map_path: str = ""  # resolved YAML path of the planner's map; "" = the world's
    band: str = ""  # a label the evaluation's summary groups by ("" = none)


@dataclass(frozen=True)
class ScenarioSet:
    robot_radius: float  # m, the body's outer radius (a polygon's circle round it)
    scenarios: list[Scenario]
    robot: dict[str, Any] = field(default_factory=dict)  # the file's robot: section

    def get(self, name: str) -> Scenario:
        for scenario in self.scenarios:
            if scenario.name == name:
                return scenario
        known = ", ".join(s.name for s in self.scenarios)
        raise ScenarioError(f"no scenario named {name!r} (known: {known})")


def load_scenarios(path: str | Path) -> ScenarioSet:
    """Parse and validate a scenario file; raise :class:`ScenarioError` on any problem."""
    path = Path(path)
    data = read_yaml(path, ScenarioError)
    robot = _robot(data, path)
    radius = _spec(robot).outer_radius  # the start's room to turn anywhere
    items = data.get("scenarios")
    if not isinstance(items, list) or not items:
        raise ScenarioError(f"{path}: 'scenarios' must be a non-empty list")
    maps: dict[str, OccupancyMap] = {}
    scenarios = []
    names: set[str] = set()
    for index, item in enumerate(items):
        scenario = _scenario(item, index, path, radius, maps)
        if scenario.name in names:
            raise ScenarioError(f"{path}: scenario {scenario.name!r} appears twice")
        names.add(scenario.name)
        scenarios.append(scenario)
    return ScenarioSet(robot_radius=radius, scenarios=scenarios, robot=robot)


def read_robot(path: str | Path) -> dict[str, Any]:
    """Only the file's ``robot:`` section, validated (what ``jde up --scenario`` hands to
    every process); the scenarios are not checked."""
    path = Path(path)
    return _robot(read_yaml(path, ScenarioError), path)


def _robot(data: Any, path: Path) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise ScenarioError(f"{path}: expected a map with a 'scenarios' list")
    _no_unknown(data, _TOP_KEYS, f"{path}")
    robot = data.get("robot", {}) or {}
    if not isinstance(robot, dict):
        raise ScenarioError(f"{path}: robot must be a map, e.g. {{radius: 0.25}}")
    _no_unknown(robot, _ROBOT_KEYS, f"{path}: robot")
    section = {str(key): value if key == "footprint" else _positive(value, f"{path}: robot.{key}")
               for key, value in robot.items()}
    try:
        _spec(section)
    except ValueError as error:
        raise ScenarioError(f"{path}: {error}") from None
    return section


def _spec(section: dict[str, Any]) -> RobotSpec:
    """The robot a scenario file's ``robot:`` section describes: the shipped robot with the
    section's keys in place of its own."""
    return RobotSpec.from_section({**node_params(ROBOT_NODE), **section})


def _scenario(item: Any, index: int, path: Path, radius: float,
              maps: dict[str, OccupancyMap]) -> Scenario:
    where = f"{path}: scenario #{index + 1}"
    if not isinstance(item, dict):
        raise ScenarioError(f"{where}: expected a map")
    name = item.get("name")
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"{where}: name must be a non-empty string")
    where = f"{path}: scenario {name!r}"
    _no_unknown(item, _SCENARIO_KEYS, where)
    if "map" not in item:
        raise ScenarioError(f"{where}: missing key 'map'")
    map_path = _map_path(item["map"], path, f"{where}: map")
    occupancy = _loaded(maps, map_path, f"{where}: map")
    known_path = ""
    if item.get("known_map") is not None:
        known_path = _map_path(item["known_map"], path, f"{where}: known_map")
        known = _loaded(maps, known_path, f"{where}: known_map")
        if not _same_area(known, occupancy):
            raise ScenarioError(f"{where}: known_map must cover the same area as map "
                                f"(origin and size)")
    band = item.get("band", "")
    if not isinstance(band, str):
        raise ScenarioError(f"{where}: band must be a string, got {band!r}")
    start = _numbers(item.get("start"), 3, f"{where}: start", "[x, y, theta]")
    if not occupancy.contains(start[0], start[1]):
        raise ScenarioError(f"{where}: start ({start[0]}, {start[1]}) is outside the map")
    if not occupancy.disc_free(start[0], start[1], radius):
        raise ScenarioError(f"{where}: start ({start[0]}, {start[1]}) is inside a wall "
                            f"(robot radius {radius} m)")
    goal = _numbers(item.get("goal"), 2, f"{where}: goal", "[x, y]")
    if "timeout_s" not in item:
        raise ScenarioError(f"{where}: missing key 'timeout_s'")
    timeout = _positive(item["timeout_s"], f"{where}: timeout_s")
    success = _positive(item.get("success_radius", DEFAULT_SUCCESS_RADIUS),
                        f"{where}: success_radius")
    obstacles = item.get("obstacles", []) or []
    if not isinstance(obstacles, list):
        raise ScenarioError(f"{where}: obstacles must be a list")
    movers = [_obstacle(o, i, name, f"{where}: obstacles[{i}]") for i, o in enumerate(obstacles)]
    optimal = item.get("optimal_time_s")
    if optimal is not None:
        optimal = _positive(optimal, f"{where}: optimal_time_s")
    return Scenario(name=name, map_path=map_path, start=(start[0], start[1], start[2]),
                    goal=(goal[0], goal[1]), timeout_s=timeout, success_radius=success,
                    obstacles=movers, optimal_time_s=optimal, known_map_path=known_path,
                    band=band)


def _same_area(a: OccupancyMap, b: OccupancyMap) -> bool:
    """Origin and extent agree to within a cell of the coarser map."""
    cell = max(a.resolution, b.resolution)
    corners = ((a.origin[0], b.origin[0]), (a.origin[1], b.origin[1]),
               (a.origin[0] + a.width * a.resolution, b.origin[0] + b.width * b.resolution),
               (a.origin[1] + a.height * a.resolution, b.origin[1] + b.height * b.resolution))
    return all(abs(p - q) < cell for p, q in corners)


def _loaded(maps: dict[str, OccupancyMap], map_path: str, where: str) -> OccupancyMap:
    if map_path not in maps:
        try:
            maps[map_path] = load_map(map_path)
        except MapError as error:
            raise ScenarioError(f"{where}: {error}") from None
    return maps[map_path]


def _map_path(value: Any, path: Path, where: str) -> str:
    if not isinstance(value, str) or not value:
        raise ScenarioError(f"{where}: expected a map file or a shipped map name")
    relative = path.parent / value
    if relative.is_file():
        return str(relative.resolve())
    try:
        return str(resolve_map_path(value))
    except MapError as error:
        raise ScenarioError(f"{where}: {error}") from None


def _obstacle(item: Any, index: int, scenario: str, where: str) -> MoverSpec:
    if not isinstance(item, dict):
        raise ScenarioError(f"{where}: expected a map")
    _no_unknown(item, _OBSTACLE_KEYS, where)
    if ("circle" in item) == ("box" in item):
        raise ScenarioError(f"{where}: give exactly one of 'circle: RADIUS' or 'box: [L, W]'")
    if "circle" in item:
        shape, size = "circle", [_positive(item["circle"], f"{where}: circle")]
    else:
        shape = "box"
        size = [_positive(v, f"{where}: box") for v in _numbers(item["box"], 2, f"{where}: box",
                                                                 "[length, width]")]
    points = item.get("path")
    if not isinstance(points, list) or not points:
        raise ScenarioError(f"{where}: path must be a non-empty list of [x, y]")
    path = [list(_numbers(p, 2, f"{where}: path[{i}]", "[x, y]")) for i, p in enumerate(points)]
    speed = item.get("speed", 0.5)
    if not _is_number(speed) or not 0.0 <= speed <= 20.0:
        raise ScenarioError(f"{where}: speed must be a number in [0, 20] m/s, got {speed!r}")
    loop = item.get("loop", True)
    if not isinstance(loop, bool):
        raise ScenarioError(f"{where}: loop must be true or false, got {loop!r}")
    name = item.get("name", f"{scenario}-{index}")
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"{where}: name must be a non-empty string")
    return MoverSpec(name=name, shape=shape, size=size, path=path, speed=float(speed), loop=loop)


def _no_unknown(item: dict, allowed: set[str], where: str) -> None:
    unknown = sorted(map(str, set(item) - allowed))
    if unknown:
        raise ScenarioError(f"{where}: unknown key(s) {', '.join(unknown)} "
                            f"(allowed: {', '.join(sorted(allowed))})")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _positive(value: Any, where: str) -> float:
    if not _is_number(value) or value <= 0:
        raise ScenarioError(f"{where}: expected a positive number, got {value!r}")
    return float(value)


def _numbers(value: Any, count: int, where: str, form: str) -> tuple[float, ...]:
    if (not isinstance(value, (list, tuple)) or len(value) != count
            or not all(_is_number(v) for v in value)):
        raise ScenarioError(f"{where}: expected {form} (numbers), got {value!r}")
    return tuple(float(v) for v in value)
