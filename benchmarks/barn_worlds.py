"""BARN worlds (Perille et al. 2020) as map_server maps and scenarios, for barn_bench.py and
``jde-eval``.

The data (``barn/barn_grids_300.npz`` of the shared benchmark directory, see its README):
300 grids of 30 × 30 cells of 0.15 m, 1 = a cylinder of radius 0.075 m on the cell centre,
rows 0 and 29 the side walls, the robot travelling along the column axis; ``path_<i>`` the
reference path (row, col) of world i.

World frame here: x along the columns, y along the rows, the map's lower-left corner at
(0, 0): column c's centre at x = (c + PAD_COLS + 0.5) · 0.15, row r's at y = (r + 0.5) · 0.15.
The grid is extended with free cells (side walls continued) to hold the start and the goal.
The published protocol: the start at row 14.5, ``start_offset`` m before column 0's centre
(2.175 m = column −14.5 in the data's README), heading +x; the goal 10 m straight ahead;
success = within 1 m of the goal, no collision, within 100 s; optimal time = the reference
path (start → path cells → goal) / 2 m/s.

The cylinders are rasterised at ``resolution`` (default 0.025 m: a cell is solid when its
centre lies inside a cylinder), so the simulator's walls, its laser and the planner all see
near-round obstacles rather than 0.15 m squares.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from scipy.spatial import cKDTree

CELL = 0.15  # m, BARN grid cell
CYLINDER = 0.075  # m, obstacle radius
SIZE = 30  # cells per side of a BARN grid
PAD_COLS = 16.5  # grid cells of free space before column 0 (edge of the map at col -16.5)
LENGTH_COLS = 80  # columns of the extended map: col -16.5 .. col 63.5 (1.7 m past the goal)
START_ROW = 14.5
START_OFFSET = 2.175  # m before column 0's centre (the data's README: column -14.5)
GOAL_DISTANCE = 10.0  # m straight ahead of the start
SUCCESS_RADIUS = 1.0  # m
TIME_LIMIT = 100.0  # s
OPTIMAL_SPEED = 2.0  # m/s, the protocol's reference speed
JACKAL = (0.508, 0.430)  # m, length × width of the Jackal
JACKAL_RADIUS = 0.22  # m: the disc we simulate (the circular stand-in)
# The Jackal as BARN's navigation stack models it, 0.46 × 0.42 m round its centre: the
# polygon footprint (robot.footprint) in place of the disc.
JACKAL_FOOTPRINT = [[0.23, 0.21], [-0.23, 0.21], [-0.23, -0.21], [0.23, -0.21]]


def robot_section(radius: float, footprint: list[list[float]] | None = None) -> dict:
    """The scenario files' and the in-process loop's ``robot:``: the disc, or the polygon."""
    return {"radius": radius, **({"footprint": footprint} if footprint else {})}


def data_file() -> Path:
    """barn_grids_300.npz in $JDE_BENCHMARKS_DIR/barn, else ../shared/benchmarks/barn beside
    the checkout."""
    base = os.environ.get("JDE_BENCHMARKS_DIR")
    root = Path(base) if base else Path(__file__).resolve().parents[2] / "shared" / "benchmarks"
    return root / "barn" / "barn_grids_300.npz"


@dataclass(frozen=True)
class BarnWorld:
    index: int
    grid: np.ndarray  # uint8 (30, 30), 1 = cylinder
    path: np.ndarray  # int (N, 2) row, col of the reference path
    start_offset: float = START_OFFSET

    def cell_xy(self, row: float, col: float) -> tuple[float, float]:
        """World (x, y) m of a (fractional) BARN cell centre."""
        return (col + PAD_COLS + 0.5) * CELL, (row + 0.5) * CELL

    @property
    def start(self) -> tuple[float, float, float]:
        x0, y = self.cell_xy(START_ROW, 0.0)
        return x0 - self.start_offset, y, 0.0

    @property
    def goal(self) -> tuple[float, float]:
        x, y, _ = self.start
        return x + GOAL_DISTANCE, y

    @property
    def reference_length(self) -> float:
        """m: start → the reference path's cells → goal (as the challenge computes it)."""
        cells = np.array([self.cell_xy(r, c) for r, c in self.path])
        points = np.vstack([self.start[:2], cells, self.goal])
        return float(np.hypot(*np.diff(points, axis=0).T).sum())

    @property
    def optimal_time(self) -> float:
        return self.reference_length / OPTIMAL_SPEED

    def cylinders(self, arena_only: bool = False) -> np.ndarray:
        """(N, 2) world centres of every cylinder, the side walls continued over the
        extension (``arena_only``: the side walls alone, as the published protocol's map)."""
        rows, cols = np.nonzero(self.grid)
        if arena_only:
            keep = (rows == 0) | (rows == SIZE - 1)
            rows, cols = rows[keep], cols[keep]
        centres = [self.cell_xy(r, c) for r, c in zip(rows, cols, strict=True)]
        first, last = -math.floor(PAD_COLS), LENGTH_COLS - math.ceil(PAD_COLS)
        for col in [*range(first, 0), *range(SIZE, last)]:
            centres += [self.cell_xy(0, col), self.cell_xy(SIZE - 1, col)]
        return np.array(centres)

    def solid(self, resolution: float, arena_only: bool = False) -> np.ndarray:
        """bool (H, W), row 0 at the bottom: cells whose centre lies inside a cylinder (of
        the side walls only with ``arena_only``)."""
        width = round(LENGTH_COLS * CELL / resolution)
        height = round(SIZE * CELL / resolution)
        xs = (np.arange(width) + 0.5) * resolution
        ys = (np.arange(height) + 0.5) * resolution
        grid_x, grid_y = np.meshgrid(xs, ys)
        distance, _ = cKDTree(self.cylinders(arena_only)).query(
            np.column_stack((grid_x.ravel(), grid_y.ravel())))
        return (distance < CYLINDER).reshape(height, width)


def load_worlds(path: Path | None = None, start_offset: float = START_OFFSET) -> list[BarnWorld]:
    """All 300 worlds of the data file."""
    path = path or data_file()
    if not path.is_file():
        raise FileNotFoundError(f"BARN data not found: {path} (set JDE_BENCHMARKS_DIR)")
    with np.load(path) as data:
        grids = data["grids"]
        return [BarnWorld(i, grids[i], data[f"path_{i}"], start_offset)
                for i in range(len(grids))]


def write_map(world: BarnWorld, directory: Path, resolution: float = 0.025,
              arena_only: bool = False) -> Path:
    """``directory/barn_NNN.{pgm,yaml}`` (map_server, trinary; ``barn_NNN_arena`` with the
    side walls only); returns the YAML path."""
    stem = f"barn_{world.index:03d}" + ("_arena" if arena_only else "")
    return write_solid_map(world.solid(resolution, arena_only), stem, directory, resolution)


BANDS = (("easy", 0, 100), ("medium", 100, 200), ("hard", 200, 300))  # world index ranges


def band_of(index: int) -> str:
    """BARN's worlds are ranked by difficulty: the band of world ``index``."""
    return next(band for band, low, high in BANDS if low <= index < high)


def scenario_entry(world: BarnWorld, map_file: str, known_map: str = "") -> dict:
    """One scenario of a jde-eval file for ``world`` (``known_map``: the planner's map)."""
    x, y, theta = world.start
    return {"name": f"barn-{world.index:03d}", "band": band_of(world.index), "map": map_file,
            **({"known_map": known_map} if known_map else {}),
            "start": [round(x, 4), round(y, 4), theta],
            "goal": [round(world.goal[0], 4), round(world.goal[1], 4)],
            "timeout_s": TIME_LIMIT, "success_radius": SUCCESS_RADIUS,
            "optimal_time_s": round(world.optimal_time, 4)}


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


def write_scenarios(worlds: list[BarnWorld], directory: Path, radius: float,
                    no_map: bool = False, footprint: list[list[float]] | None = None) -> Path:
    """The maps and ``directory/barn.yaml``; ``no_map``: the planner is given the arena
    only (the published protocol), the cylinders are seen by the laser; ``footprint``: the
    robot is that polygon rather than the disc of ``radius``."""
    entries = [scenario_entry(world, write_map(world, directory).name,
                              write_map(world, directory, arena_only=True).name
                              if no_map else "") for world in worlds]
    path = directory / "barn.yaml"
    text = yaml.safe_dump({"robot": robot_section(radius, footprint), "scenarios": entries},
                          sort_keys=False, default_flow_style=None)
    path.write_text("# BARN worlds (benchmarks/barn_bench.py --write-scenarios): jde-eval "
                    f"{path.name} --json barn.json\n" + text)
    return path
