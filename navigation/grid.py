"""Grid geometry shared by the navigation modules.

Cell (r, c) covers x ∈ [ox + c·res, ox + (c+1)·res), y ∈ [oy + r·res, oy + (r+1)·res):
row 0 is the bottom of the map. "Cell coordinates" (u, v) are continuous column/row
coordinates with cell centres at integers.
"""

from __future__ import annotations

import math

import numpy as np

Origin = tuple[float, float]


def world_to_cell(x: float, y: float, resolution: float, origin: Origin) -> tuple[int, int]:
    """(row, col) of the cell containing world point (x, y) m; may be outside the grid."""
    return (math.floor((y - origin[1]) / resolution), math.floor((x - origin[0]) / resolution))


def cell_to_world(row: float, col: float, resolution: float, origin: Origin) -> tuple[float, float]:
    """World coordinates (m) of the centre of cell (row, col) (fractional cells allowed)."""
    return (origin[0] + (col + 0.5) * resolution, origin[1] + (row + 0.5) * resolution)


def inside(shape: tuple[int, ...], row: int, col: int) -> bool:
    return 0 <= row < shape[0] and 0 <= col < shape[1]


def sample(grid: np.ndarray, x: float, y: float, resolution: float, origin: Origin,
           outside: float = math.inf) -> float:
    """Value of the cell containing world point (x, y) m, ``outside`` beyond the grid."""
    row, col = world_to_cell(x, y, resolution, origin)
    return float(grid[row, col]) if inside(grid.shape, row, col) else outside


def cells_to_world(uv: np.ndarray, resolution: float, origin: Origin) -> np.ndarray:
    """(N, 2) cell coordinates (col, row; centres at integers) → (N, 2) world x, y in m."""
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    return np.column_stack((origin[0] + (uv[:, 0] + 0.5) * resolution,
                            origin[1] + (uv[:, 1] + 0.5) * resolution))


def path_length(points: np.ndarray) -> float:
    """Length (m) of an (N, 2) polyline."""
    points = np.asarray(points, np.float64).reshape(-1, 2)
    return float(np.hypot(*np.diff(points, axis=0).T).sum()) if len(points) > 1 else 0.0
