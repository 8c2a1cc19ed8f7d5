"""Regenerate the shipped maps (``office`` and ``small``) deterministically.

    python -m maps.generate            # rewrites maps/office.{yaml,pgm} and maps/small.{yaml,pgm}

Each map is a list of wall/furniture rectangles and of openings (doors) carved out of them,
in metres with the origin at the lower-left corner. The named places of ``maps/README.md``
(start points, destinations, doors, the narrow passage) refer to these coordinates.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from maps.loader import MAPS_DIR

Rect = tuple[float, float, float, float]  # x0, y0, x1, y1 in m
WALL = 0.2  # m, wall thickness
FREE_PIXEL, OCCUPIED_PIXEL = 254, 0


@dataclass
class Layout:
    name: str
    width_m: float
    height_m: float
    resolution: float  # m per pixel
    solids: list[Rect] = field(default_factory=list)
    openings: list[Rect] = field(default_factory=list)
    comment: str = ""


def _outer(width: float, height: float) -> list[Rect]:
    return [(0, 0, width, WALL), (0, height - WALL, width, height),
            (0, 0, WALL, height), (width - WALL, 0, width, height)]


def _hwall(y: float, x0: float, x1: float) -> Rect:
    """A horizontal wall whose lower face is at y (m)."""
    return (x0, y, x1, y + WALL)


def _vwall(x: float, y0: float, y1: float) -> Rect:
    """A vertical wall whose left face is at x (m)."""
    return (x, y0, x + WALL, y1)


def office() -> Layout:
    """A ~40 × 25 m floor: a main east-west corridor (y 11.0-13.5) with five rooms north of
    it, a north-south corridor (x 18.5-21.0) going south from it, four rooms west of that
    corridor and two labs east of it. Doors are 1.2 m; one 0.95 m passage joins rooms N1-N2.
    """
    w, h = 40.0, 25.0
    solids = _outer(w, h)
    openings: list[Rect] = []
    # Main corridor: free for y in [11.0, 13.5].
    solids += [_hwall(10.8, 0, w), _hwall(13.5, 0, w)]
    # North rooms N1..N5, partitions at x = 8, 16, 24, 32; doors onto the corridor.
    for x in (8.0, 16.0, 24.0, 32.0):
        solids.append(_vwall(x - WALL / 2, 13.5, h))
    for cx in (4.0, 12.0, 20.0, 28.0, 36.0):
        openings.append((cx - 0.6, 13.4, cx + 0.6, 13.8))
    openings.append((7.8, 19.0, 8.2, 19.95))  # the narrow passage N1-N2 (0.95 m)
    openings.append((23.8, 22.0, 24.2, 23.2))  # door N3-N4
    # North-south corridor: free for x in [18.5, 21.0], open onto the main corridor.
    solids += [_vwall(18.3, 0, 10.8), _vwall(21.0, 0, 10.8)]
    openings.append((18.5, 10.7, 21.0, 11.1))
    # South-west rooms SW1 (NW), SW2 (NE), SW3 (SW), SW4 (SE) of the block x < 18.3.
    solids += [_hwall(5.4, 0, 18.3), _vwall(8.9, 0, 10.8)]
    openings += [(3.9, 10.7, 5.1, 11.1), (12.9, 10.7, 14.1, 11.1)]  # SW1, SW2 → corridor
    openings.append((3.0, 5.3, 4.2, 5.7))  # SW1 → SW3
    openings.append((8.8, 2.0, 9.2, 3.2))  # SW3 → SW4
    openings.append((18.2, 2.0, 18.6, 3.2))  # SW4 → north-south corridor
    # East labs E1 (x 21.2-30) and E2 (x 30-39.8).
    solids.append(_vwall(29.9, 0, 10.8))
    openings.append((20.9, 7.0, 21.3, 8.2))  # E1 → north-south corridor
    openings.append((29.8, 2.0, 30.2, 3.2))  # E1 → E2
    openings.append((34.0, 10.7, 35.2, 11.1))  # E2 → main corridor
    # Furniture-like blocks (tables, shelves, a pillar in the corridor).
    solids += [
        (2.0, 17.0, 4.0, 18.0),  # N1 table
        (10.0, 20.0, 13.0, 21.0),  # N2 table
        (17.0, 23.6, 23.0, 24.8),  # N3 shelves along the north wall
        (26.0, 16.5, 27.0, 20.5),  # N4 desk row
        (34.0, 16.0, 37.0, 17.0),  # N5 table
        (11.0, 7.0, 15.0, 8.0),  # SW2 table
        (24.0, 3.0, 26.0, 6.0),  # E1 bench
        (34.8, 4.8, 35.2, 5.2),  # E2 pillar
        (30.0, 12.05, 30.4, 12.45),  # pillar in the main corridor
    ]
    return Layout("office", w, h, 0.05, solids, openings,
                  "office floor: see maps/README.md for named places")


def small() -> Layout:
    """A 10 × 8 m map: two rooms joined by a 1.2 m door at x = 6, one box obstacle."""
    w, h = 10.0, 8.0
    solids = _outer(w, h) + [_vwall(5.9, 0, h), (2.5, 5.0, 3.5, 6.0)]
    openings = [(5.8, 3.4, 6.2, 4.6)]
    return Layout("small", w, h, 0.05, solids, openings,
                  "small test map: see maps/README.md")


def rasterise(layout: Layout) -> np.ndarray:
    """Image pixels (row 0 = top): a cell is occupied when its centre is in a solid and in
    no opening."""
    cols = round(layout.width_m / layout.resolution)
    rows = round(layout.height_m / layout.resolution)
    xs = (np.arange(cols) + 0.5) * layout.resolution
    ys = (np.arange(rows) + 0.5) * layout.resolution
    grid = np.zeros((rows, cols), dtype=bool)  # row 0 = bottom here

    def mask(rect: Rect) -> np.ndarray:
        x0, y0, x1, y1 = rect
        return ((ys >= y0) & (ys < y1))[:, None] & ((xs >= x0) & (xs < x1))[None, :]

    for rect in layout.solids:
        grid |= mask(rect)
    for rect in layout.openings:
        grid &= ~mask(rect)
    pixels = np.where(grid, OCCUPIED_PIXEL, FREE_PIXEL).astype(np.uint8)
    return pixels[::-1]


def write(layout: Layout, directory: Path) -> None:
    pixels = rasterise(layout)
    header = f"P5\n# {layout.comment}\n{pixels.shape[1]} {pixels.shape[0]}\n255\n".encode()
    (directory / f"{layout.name}.pgm").write_bytes(header + pixels.tobytes())
    (directory / f"{layout.name}.yaml").write_text(
        f"# Generated by maps/generate.py ({layout.comment}).\n"
        f"image: {layout.name}.pgm\n"
        f"mode: trinary\n"
        f"resolution: {layout.resolution}\n"
        f"origin: [0.0, 0.0, 0.0]\n"
        f"negate: 0\n"
        f"occupied_thresh: 0.65\n"
        f"free_thresh: 0.196\n")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Regenerate the shipped maps (deterministic).")
    parser.add_argument("--out", type=Path, default=MAPS_DIR,
                        help="output directory (default: the maps package)")
    args = parser.parse_args(argv)
    for layout in (office(), small()):
        write(layout, args.out)
        print(f"wrote {args.out / layout.name}.yaml")


if __name__ == "__main__":
    main()
