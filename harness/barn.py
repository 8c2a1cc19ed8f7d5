"""BARN worlds (Perille et al. 2020) as map_server maps and a jde-eval scenario file.

The data: ``barn/barn_grids_300.npz`` of the shared benchmark directory (its README): 300
grids of 30 × 30 cells of 0.15 m, 1 = a cylinder of radius 0.075 m on the cell centre, rows 0
and 29 the side walls, the robot travelling along the column axis. The published protocol:
start at row 14.5, 2.175 m before column 0's centre, heading +columns; goal 10 m straight
ahead; success within 1 m of it within 100 s. The grid is extended with free cells (side
walls continued) to hold start and goal; world x runs along the columns, y along the rows,
the map's lower-left corner at (0, 0).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import yaml

CELL = 0.15  # m, BARN grid cell
CYLINDER = 0.075  # m, obstacle radius
SIZE = 30  # cells per side
PAD = 17  # extension cells before column 0 (and LENGTH - SIZE - PAD after column 29)
LENGTH = 71  # columns of the extended world
START_OFFSET = 2.175  # m before column 0's centre
GOAL_DISTANCE = 10.0  # m straight ahead
SUCCESS_RADIUS = 1.0  # m
TIME_LIMIT = 100.0  # s sim


def data_file() -> Path:
    """``$JDE_BENCHMARKS_DIR/barn/barn_grids_300.npz``, else ``../shared/benchmarks`` beside
    the checkout."""
    base = os.environ.get("JDE_BENCHMARKS_DIR")
    root = Path(base) if base else Path(__file__).resolve().parents[2] / "shared" / "benchmarks"
    return root / "barn" / "barn_grids_300.npz"


def load_grids(path: Path | None = None) -> np.ndarray:
    """uint8 (300, 30, 30), 1 = cylinder; FileNotFoundError naming the file."""
    path = path or data_file()
    if not path.is_file():
        raise FileNotFoundError(f"BARN data not found: {path} (set JDE_BENCHMARKS_DIR)")
    with np.load(path) as data:
        return data["grids"]


def solid(grid: np.ndarray, resolution: float) -> np.ndarray:
    """bool (H, W), row 0 at the BOTTOM: cells whose centre lies inside a cylinder."""
    extended = np.zeros((SIZE, LENGTH), dtype=bool)
    extended[:, PAD:PAD + SIZE] = grid.astype(bool)
    extended[[0, SIZE - 1], :] = True  # the side walls go on over the extension
    height, width = round(SIZE * CELL / resolution), round(LENGTH * CELL / resolution)
    ys, xs = (np.arange(height) + 0.5) * resolution, (np.arange(width) + 0.5) * resolution
    result = np.zeros((height, width), dtype=bool)
    for row, col in np.argwhere(extended):
        cx, cy = (col + 0.5) * CELL, (row + 0.5) * CELL
        near_y = np.abs(ys - cy) < CYLINDER
        near_x = np.abs(xs - cx) < CYLINDER
        patch = ((ys[near_y, None] - cy) ** 2 + (xs[None, near_x] - cx) ** 2) < CYLINDER ** 2
        result[np.ix_(near_y, near_x)] |= patch
    return result


def write_map(grid: np.ndarray, stem: str, directory: Path, resolution: float = 0.05) -> Path:
    """``directory/STEM.{pgm,yaml}`` (map_server, trinary); the YAML's path."""
    return write_solid_map(solid(grid, resolution), stem, directory, resolution)


def write_solid_map(cells: np.ndarray, stem: str, directory: Path, resolution: float) -> Path:
    """``directory/STEM.{pgm,yaml}`` (map_server, trinary) of bool ``cells`` (True = solid,
    row 0 at the BOTTOM); the YAML's path."""
    directory.mkdir(parents=True, exist_ok=True)
    pixels = np.where(cells[::-1], 0, 254).astype(np.uint8)  # image row 0 = top
    height, width = pixels.shape
    (directory / f"{stem}.pgm").write_bytes(f"P5\n{width} {height}\n255\n".encode()
                                            + pixels.tobytes())
    path = directory / f"{stem}.yaml"
    path.write_text(f"image: {stem}.pgm\nmode: trinary\nresolution: {resolution}\n"
                    "origin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\n"
                    "free_thresh: 0.196\n")
    return path


def start_and_goal() -> tuple[list[float], list[float]]:
    """The protocol's start [x, y, theta] and goal [x, y] (the same in every world)."""
    y = (14.5 + 0.5) * CELL
    x = (PAD + 0.5) * CELL - START_OFFSET
    return [round(x, 4), round(y, 4), 0.0], [round(x + GOAL_DISTANCE, 4), round(y, 4)]


def write_scenarios(indices: list[int], directory: Path, robot_radius: float,
                    resolution: float = 0.05) -> Path:
    """Maps of the BARN worlds ``indices`` and ``directory/barn.yaml`` for jde-eval."""
    grids = load_grids()
    start, goal = start_and_goal()
    scenarios = [{"name": f"barn-{i:03d}",
                  "map": write_map(grids[i], f"barn_{i:03d}", directory, resolution).name,
                  "start": start, "goal": goal, "timeout_s": TIME_LIMIT,
                  "success_radius": SUCCESS_RADIUS} for i in indices]
    path = directory / "barn.yaml"
    path.write_text(yaml.safe_dump({"robot": {"radius": robot_radius},
                                    "scenarios": scenarios}, sort_keys=False))
    return path
