"""A planner's map that differs from the world (``known_map:``): the scenario key, the
simulator serving it to map queries while its walls and laser stay the world's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from benchmarks.barn_worlds import write_solid_map
from jde_runtime.wire.keys import Keys
from maps import MAPS_DIR, load_map
from simulator.engine import SimConfig, Simulation
from simulator.scenario import ScenarioError, load_scenarios
from simulator.sim_messages import SimReset


def _arena(tmp_path: Path) -> Path:
    """The small map's outer walls only, the same area."""
    world = load_map(MAPS_DIR / "small.yaml")
    solid = np.zeros_like(world.solid)
    solid[[0, -1], :] = solid[:, [0, -1]] = True
    return write_solid_map(solid, "arena", tmp_path, world.resolution)


def _file(tmp_path: Path, known: str, band: str = "hard") -> Path:
    path = tmp_path / "set.yaml"
    path.write_text(f"scenarios:\n  - name: blind\n    map: small\n    known_map: {known}\n"
                    f"    band: {band}\n    start: [1.5, 1.5, 0.0]\n    goal: [8.5, 6.5]\n"
                    "    timeout_s: 30\n  - name: seen\n    map: small\n"
                    "    start: [1.5, 1.5, 0.0]\n    goal: [8.5, 6.5]\n    timeout_s: 30\n")
    return path


def test_scenario_known_map_and_band(tmp_path: Path) -> None:
    arena = _arena(tmp_path)
    blind, seen = load_scenarios(_file(tmp_path, arena.name)).scenarios
    assert blind.known_map_path == str(arena.resolve()) and blind.band == "hard"
    assert seen.known_map_path == "" and seen.band == ""
    other = write_solid_map(np.zeros((10, 10), bool), "tiny", tmp_path, 0.05)
    with pytest.raises(ScenarioError, match="known_map must cover the same area"):
        load_scenarios(_file(tmp_path, other.name))
    with pytest.raises(ScenarioError, match="band must be a string"):
        load_scenarios(_file(tmp_path, arena.name, band="[1]"))


def test_simulator_serves_the_known_map_and_keeps_the_world(tmp_path: Path) -> None:
    arena = _arena(tmp_path)
    sim = Simulation(SimConfig(), Keys("t"), lambda key, message: None)
    assert sim.configure(SimReset(map="small", pose=[1.5, 1.5, 0.0],
                                  known_map=str(arena))).ok
    world = load_map("small")
    served = sim.grid_message().cells_array()
    assert (served != 0).sum() == load_map(arena).solid.sum() < world.solid.sum()
    assert sim.map.solid.sum() == world.solid.sum()  # the body and laser see every wall
    version = sim.map_version
    assert sim.configure(SimReset(map="small", pose=[1.5, 1.5, 0.0])).ok
    assert sim.map_version == version + 1  # the world's own map again: a new map for planners
    assert (sim.grid_message().cells_array() != 0).sum() == world.solid.sum()
