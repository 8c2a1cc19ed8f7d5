"""ROS map_server maps: a YAML description plus a PGM/PNG image → :class:`OccupancyMap`.

YAML fields (as map_server reads them): ``image`` (path relative to the YAML),
``resolution`` (m/cell), ``origin`` ([x, y, yaw] of the lower-left pixel, m and rad),
``negate`` (0/1), ``occupied_thresh``, ``free_thresh`` (probabilities in [0, 1]) and the
optional ``mode`` (``trinary`` default, ``scale`` or ``raw``). Image row 0 is the TOP of the
map; the grids of :class:`OccupancyMap` are flipped so row 0 is the BOTTOM (y = origin y).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from PIL import Image, UnidentifiedImageError

from jde_runtime.wire.codec import MAX_COORD
from robot_interface.messages import OccupancyGrid

MAPS_DIR = Path(__file__).resolve().parent
MODES = ("trinary", "scale", "raw")
FREE, OCCUPIED, UNKNOWN = 0, 1, 2
RAW_UNKNOWN = 255  # raw mode: pixel 255 is "no information", as in map_server
# Largest image accepted, checked from the header before any pixel is decoded: 5000 × 5000
# cells (250 × 250 m at 5 cm) keeps the planner's fields (a few float32 grids) near 100 MB
# each and the map within the OccupancyGrid message bounds; larger images are refused.
MAX_CELLS = 25_000_000
MAX_SIDE = 20_000  # cells, either side
RESOLUTION_RANGE = (1e-4, 100.0)  # m per cell, as OccupancyGrid.resolution
MAX_YAML_BYTES = 4 * 1024 * 1024  # a map or scenario YAML larger than this is refused unread


class MapError(ValueError):
    """A map that cannot be loaded; the message names the file and the problem."""


@dataclass(frozen=True, eq=False)
class OccupancyMap:
    """An occupancy grid in the world frame. Row 0 is the bottom row (y = origin y).

    Cell (r, c) covers x ∈ [ox + c·res, ox + (c+1)·res), y ∈ [oy + r·res, oy + (r+1)·res).
    ``origin`` is (x m, y m, yaw rad); a non-zero yaw is kept but not applied (as most
    consumers of map_server maps do).
    """

    name: str
    source: str
    resolution: float
    origin: tuple[float, float, float]
    occupied: np.ndarray
    unknown: np.ndarray

    @property
    def height(self) -> int:
        return int(self.occupied.shape[0])

    @property
    def width(self) -> int:
        return int(self.occupied.shape[1])

    @property
    def width_m(self) -> float:
        return self.width * self.resolution

    @property
    def height_m(self) -> float:
        return self.height * self.resolution

    @property
    def solid(self) -> np.ndarray:
        """Cells a body cannot enter and a laser cannot cross: occupied or unknown."""
        return self.occupied | self.unknown

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of the cell holding world point (x, y) m; may lie outside the grid."""
        col = math.floor((x - self.origin[0]) / self.resolution)
        row = math.floor((y - self.origin[1]) / self.resolution)
        return row, col

    def cell_to_world(self, row: int, col: int) -> tuple[float, float]:
        """World coordinates (m) of the centre of cell (row, col)."""
        return (self.origin[0] + (col + 0.5) * self.resolution,
                self.origin[1] + (row + 0.5) * self.resolution)

    def contains(self, x: float, y: float) -> bool:
        row, col = self.world_to_cell(x, y)
        return 0 <= row < self.height and 0 <= col < self.width

    def blocked(self, x: float, y: float) -> bool:
        """True when (x, y) is occupied, unknown or outside the map."""
        row, col = self.world_to_cell(x, y)
        if not (0 <= row < self.height and 0 <= col < self.width):
            return True
        return bool(self.occupied[row, col] or self.unknown[row, col])

    def disc_free(self, x: float, y: float, radius: float) -> bool:
        """True when no blocked cell (nor the map border) touches the disc (m)."""
        r0, c0 = self.world_to_cell(x - radius, y - radius)
        r1, c1 = self.world_to_cell(x + radius, y + radius)
        if r0 < 0 or c0 < 0 or r1 >= self.height or c1 >= self.width:
            return False
        rows = np.arange(r0, r1 + 1)
        cols = np.arange(c0, c1 + 1)
        # Distance from the centre to the nearest point of each cell.
        cx0 = self.origin[0] + cols * self.resolution
        cy0 = self.origin[1] + rows * self.resolution
        dx = np.maximum(np.maximum(cx0 - x, x - (cx0 + self.resolution)), 0.0)
        dy = np.maximum(np.maximum(cy0 - y, y - (cy0 + self.resolution)), 0.0)
        near = (dy[:, None] ** 2 + dx[None, :] ** 2) < radius * radius
        return not bool((self.solid[r0:r1 + 1, c0:c1 + 1] & near).any())

    def cells(self) -> np.ndarray:
        """u1 grid: 0 free, 1 occupied, 2 unknown (row 0 = bottom)."""
        cells = np.zeros(self.occupied.shape, dtype=np.uint8)
        cells[self.unknown] = UNKNOWN
        cells[self.occupied] = OCCUPIED
        return cells

    def to_message(self, version: int) -> OccupancyGrid:
        return OccupancyGrid(name=self.name, version=version, resolution=self.resolution,
                             width=self.width, height=self.height,
                             cells=np.ascontiguousarray(self.cells()).tobytes(),
                             origin_x=self.origin[0], origin_y=self.origin[1])

    @classmethod
    def from_message(cls, message: OccupancyGrid) -> OccupancyMap:
        """Inverse of :meth:`to_message` (the yaw is not transmitted: 0)."""
        cells = message.cells_array()
        return cls(name=message.name, source=message.name, resolution=message.resolution,
                   origin=(message.origin_x, message.origin_y, 0.0),
                   occupied=cells == OCCUPIED, unknown=cells == UNKNOWN)


def shipped_maps() -> list[str]:
    """Names of the maps shipped inside this package."""
    return sorted(path.stem for path in MAPS_DIR.glob("*.yaml"))


def inside(path: Path, within: Sequence[Path]) -> bool:
    """Whether ``path`` (symbolic links followed) lies in one of the directories ``within``."""
    real = path.resolve()
    return any(real.is_relative_to(directory.resolve()) for directory in within)


def resolve_map_path(path_or_name: str | Path, within: Sequence[Path] = ()) -> Path:
    """The YAML path of a shipped map name (``office``) or of a path to a YAML file; with
    ``within``, only a path inside those directories (checked before the file is looked at:
    the error says nothing of a file elsewhere, not even whether it exists)."""
    text = str(path_or_name)
    if not text:
        raise MapError("empty map name")
    candidate = Path(text)
    if candidate.suffix.lower() in (".yaml", ".yml") or candidate.parent != Path("."):
        shipped = MAPS_DIR / candidate.name
        if within and not inside(candidate, within):
            if candidate.parent == Path(".") and shipped.is_file():
                return shipped
            raise MapError(f"map {text!r} is not among the allowed maps (the shipped ones, "
                           "the scenario's directory or a --maps directory)")
        if candidate.is_file():
            return candidate.resolve()
        if candidate.parent == Path(".") and shipped.is_file():
            return shipped
        raise MapError(f"map file {text} does not exist")
    shipped = MAPS_DIR / f"{text}.yaml"
    if shipped.is_file():
        return shipped
    raise MapError(f"unknown map {text!r}: not a YAML path nor a shipped map "
                   f"({', '.join(shipped_maps())})")


def read_yaml(path: Path, error: type[Exception]) -> Any:
    """The YAML document at ``path``; ``error`` with a one-line message naming the file when
    it cannot be read or parsed."""
    try:
        size = path.stat().st_size
        if size > MAX_YAML_BYTES:  # a map or scenario description is a few kB
            raise error(f"{path}: {size:,} bytes is above the limit of {MAX_YAML_BYTES:,} for "
                        "a YAML description")
        return yaml.safe_load(path.read_text())
    except OSError as problem:
        raise error(f"{path}: cannot read ({problem.strerror})") from None
    except yaml.YAMLError as problem:
        raise error(f"{path}: not valid YAML ({str(problem).splitlines()[0]})") from None


def load_map(path_or_name: str | Path, within: Sequence[Path] = ()) -> OccupancyMap:
    """Load a shipped map by name or a map_server YAML by path; raise :class:`MapError`.
    With ``within`` (a simulator answering the network), the YAML and its image must both
    lie inside those directories."""
    path = resolve_map_path(path_or_name, within)
    spec = read_yaml(path, MapError)
    if not isinstance(spec, dict):
        raise MapError(f"{path}: expected a map of map_server fields")
    image_name = _field(spec, "image", str, path)
    resolution = _number(spec, "resolution", path)
    low, high = RESOLUTION_RANGE
    if not low <= resolution <= high:
        raise MapError(f"{path}: resolution must be in [{low:g}, {high:g}] m per cell, "
                       f"got {resolution}")
    origin = _field(spec, "origin", list, path)
    if (not isinstance(origin, list) or len(origin) != 3
            or not all(_is_number(value) for value in origin)):
        raise MapError(f"{path}: origin must be [x, y, yaw], got {origin!r}")
    if not all(abs(value) <= MAX_COORD for value in origin):
        raise MapError(f"{path}: origin must lie within ±{MAX_COORD:g} m, got {origin!r}")
    negate = spec.get("negate", 0)
    if negate not in (0, 1) or isinstance(negate, float):
        raise MapError(f"{path}: negate must be 0 or 1, got {negate!r}")
    occupied_thresh = _number(spec, "occupied_thresh", path)
    free_thresh = _number(spec, "free_thresh", path)
    if not 0.0 <= free_thresh <= occupied_thresh <= 1.0:
        raise MapError(f"{path}: need 0 <= free_thresh <= occupied_thresh <= 1, got "
                       f"{free_thresh} and {occupied_thresh}")
    mode = spec.get("mode", "trinary")
    if mode not in MODES:
        raise MapError(f"{path}: unknown mode {mode!r} (expected one of {', '.join(MODES)})")
    image_path = (path.parent / image_name).resolve()
    if within and not inside(image_path, within):
        raise MapError(f"{path}: its image is not among the allowed maps' files")
    pixels, alpha = _read_image(image_path, path)
    occupied, unknown = classify(pixels, negate=bool(negate), occupied_thresh=occupied_thresh,
                                 free_thresh=free_thresh, mode=mode)
    if mode == "scale" and alpha is not None:
        # As map_server: in scale mode a transparent pixel carries no information.
        transparent = alpha < 255
        unknown = unknown | transparent
        occupied = occupied & ~transparent
    return OccupancyMap(name=path.stem, source=str(path), resolution=float(resolution),
                        origin=(float(origin[0]), float(origin[1]), float(origin[2])),
                        occupied=np.ascontiguousarray(occupied[::-1]),
                        unknown=np.ascontiguousarray(unknown[::-1]))


def classify(pixels: np.ndarray, *, negate: bool, occupied_thresh: float, free_thresh: float,
             mode: str) -> tuple[np.ndarray, np.ndarray]:
    """(occupied, unknown) boolean grids of an 8-bit image, in image row order.

    trinary and scale threshold the occupancy p = (255 - v) / 255 (v / 255 when negated):
    p > occupied_thresh occupied, p < free_thresh free, else unknown (scale's graded values
    in between are unknown to a boolean grid; scale also makes transparent pixels unknown,
    see :func:`load_map`). raw reads v as a percentage: v > 100·occupied
    occupied, v < 100·free free, v = 255 unknown.
    """
    values = pixels.astype(np.float64)
    if mode == "raw":
        unknown = pixels == RAW_UNKNOWN
        occupied = (values > occupied_thresh * 100.0) & ~unknown
        free = (values < free_thresh * 100.0) & ~unknown
        return occupied, ~(occupied | free)
    if negate:
        values = 255.0 - values
    probability = (255.0 - values) / 255.0
    occupied = probability > occupied_thresh
    free = probability < free_thresh
    return occupied, ~(occupied | free)


def _read_image(image_path: Path, yaml_path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """(8-bit value, alpha or None) of the image; colour is averaged over the channels."""
    if not image_path.is_file():
        raise MapError(f"{yaml_path}: image {image_path.name} not found ({image_path})")
    try:
        with Image.open(image_path) as image:
            _check_size(image.size, image_path, yaml_path)  # from the header: nothing decoded
            image.load()
            alpha = None
            if image.mode in ("RGBA", "LA", "PA") or "transparency" in image.info:
                alpha = np.asarray(image.convert("RGBA"), dtype=np.uint8)[..., 3].copy()
            if image.mode in ("L", "I;16", "I", "F") or image.mode.startswith("I;"):
                values = np.asarray(image.convert("L"), dtype=np.uint8).copy()
            else:
                rgb = np.asarray(image.convert("RGB"), dtype=np.float64)
                values = np.rint(rgb.mean(axis=2)).astype(np.uint8)
            return values, alpha
    except MapError:
        raise
    except Image.DecompressionBombError as error:  # Pillow's own, larger, limit hit first
        raise MapError(f"{yaml_path}: image {image_path.name} is above the limit of "
                       f"{MAX_CELLS:,} cells ({error})") from None
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as error:
        raise MapError(f"{yaml_path}: cannot read image {image_path.name} ({error})") from None


def _check_size(size: tuple[int, int], image_path: Path, yaml_path: Path) -> None:
    width, height = size
    if width * height > MAX_CELLS or max(width, height) > MAX_SIDE:
        raise MapError(f"{yaml_path}: image {image_path.name} is {width}×{height} pixels, above "
                       f"the limit of {MAX_CELLS:,} cells ({MAX_SIDE:,} per side)")


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _number(spec: dict, key: str, path: Path) -> float:
    value = _field(spec, key, object, path)
    if not _is_number(value):
        raise MapError(f"{path}: {key} must be a number, got {value!r}")
    return float(value)


def _field(spec: dict, key: str, kind: type, path: Path) -> object:
    if key not in spec:
        raise MapError(f"{path}: missing field {key!r}")
    value = spec[key]
    if kind is not object and not isinstance(value, kind):
        raise MapError(f"{path}: {key} must be a {kind.__name__}, got {value!r}")
    return value
