"""Static walls from an occupancy grid as few axis-aligned rectangles."""

from __future__ import annotations

import numpy as np

CellRect = tuple[int, int, int, int]  # row0, col0, row1, col1: rows [row0, row1), cols [col0, col1)


def merge_rectangles(solid: np.ndarray) -> list[CellRect]:
    """Cover the True cells of ``solid`` exactly with disjoint rectangles.

    Each row is cut into runs of solid cells; a run extends the rectangle above it when that
    rectangle spans exactly the same columns. Walls and furniture, mostly straight, come out
    as a few rectangles each rather than one shape per cell.
    """
    grid = np.asarray(solid, dtype=bool)
    height, width = grid.shape
    padded = np.zeros((height, width + 2), dtype=np.int8)
    padded[:, 1:-1] = grid
    edges = np.diff(padded, axis=1)  # +1 where a run starts, -1 one past where it ends
    open_rects: dict[tuple[int, int], int] = {}  # (col0, col1) → row0
    done: list[CellRect] = []
    for row in range(height):
        starts = np.flatnonzero(edges[row] == 1)
        ends = np.flatnonzero(edges[row] == -1)
        runs = set(zip(starts.tolist(), ends.tolist(), strict=True))
        for key in list(open_rects):
            if key not in runs:
                done.append((open_rects.pop(key), key[0], row, key[1]))
        for key in runs:
            open_rects.setdefault(key, row)
    done.extend((row0, key[0], height, key[1]) for key, row0 in open_rects.items())
    return sorted(done)
