"""Map loading: every map_server field, the row flip, bad files, shipped and public maps."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from maps import MapError, OccupancyMap, load_map, shipped_maps
from maps.generate import main as generate_main

REPO = Path(__file__).resolve().parents[1]
PUBLIC_MAPS = Path(os.environ.get("JDE_BENCHMARKS_DIR",
                                  REPO.parent / "shared" / "benchmarks")) / "maps"

YAML = """image: {image}
resolution: {resolution}
origin: {origin}
negate: {negate}
occupied_thresh: {occ}
free_thresh: {free}
{extra}"""


def write_map(tmp_path: Path, pixels: np.ndarray, *, name: str = "m", fmt: str = "pgm",
              resolution: float = 0.1, origin: str = "[0.0, 0.0, 0.0]", negate: int = 0,
              occ: float = 0.65, free: float = 0.196, extra: str = "") -> Path:
    image = tmp_path / f"{name}.{fmt}"
    Image.fromarray(pixels).save(image)
    path = tmp_path / f"{name}.yaml"
    path.write_text(YAML.format(image=image.name, resolution=resolution, origin=origin,
                                negate=negate, occ=occ, free=free, extra=extra))
    return path


def test_row_flip_and_geometry(tmp_path: Path) -> None:
    pixels = np.full((4, 6), 254, dtype=np.uint8)
    pixels[0, 0] = 0  # image top-left → world top-left
    pixels[3, 5] = 0  # image bottom-right → world row 0, last column
    m = load_map(write_map(tmp_path, pixels, resolution=0.5, origin="[-1.0, 2.0, 0.0]"))
    assert (m.height, m.width) == (4, 6)
    assert m.occupied[3, 0] and m.occupied[0, 5] and m.occupied.sum() == 2
    assert (m.width_m, m.height_m) == (3.0, 2.0)
    assert m.origin == (-1.0, 2.0, 0.0)
    # Cell (0, 5) covers x ∈ [1.5, 2.0), y ∈ [2.0, 2.5).
    assert m.world_to_cell(1.6, 2.1) == (0, 5)
    assert m.cell_to_world(0, 5) == pytest.approx((1.75, 2.25))
    assert m.blocked(1.75, 2.25) and not m.blocked(0.0, 2.25)
    assert m.contains(-0.99, 2.01) and not m.contains(-1.01, 2.5) and not m.contains(0, 4.1)
    assert m.blocked(-1.5, 2.5)  # outside = blocked


def test_thresholds_and_negate(tmp_path: Path) -> None:
    # occupancy p = (255 - v) / 255: 0 → 1.0, 100 → 0.61, 200 → 0.216, 230 → 0.098, 254 → 0.
    pixels = np.array([[0, 100, 200, 230, 254]], dtype=np.uint8)
    m = load_map(write_map(tmp_path, pixels, occ=0.65, free=0.196))
    assert m.occupied[0].tolist() == [True, False, False, False, False]
    assert m.unknown[0].tolist() == [False, True, True, False, False]
    m = load_map(write_map(tmp_path, pixels, name="t2", occ=0.5, free=0.3))
    assert m.occupied[0].tolist() == [True, True, False, False, False]
    assert m.unknown[0].tolist() == [False, False, False, False, False]
    m = load_map(write_map(tmp_path, pixels, name="neg", negate=1))
    assert m.occupied[0].tolist() == [False, False, True, True, True]
    assert m.unknown[0].tolist() == [False, True, False, False, False]


def test_modes(tmp_path: Path) -> None:
    pixels = np.array([[0, 50, 80, 255, 120]], dtype=np.uint8)
    raw = load_map(write_map(tmp_path, pixels, name="raw", extra="mode: raw\n"))
    # raw: v is the occupancy in percent; 255 = unknown.
    assert raw.occupied[0].tolist() == [False, False, True, False, True]
    assert raw.unknown[0].tolist() == [False, True, False, True, False]
    trinary = load_map(write_map(tmp_path, pixels, name="tri", extra="mode: trinary\n"))
    # trinary: p = (255 - v) / 255 = 1.0, 0.80, 0.69, 0.0, 0.53.
    assert trinary.occupied[0].tolist() == [True, True, True, False, False]
    assert trinary.unknown[0].tolist() == [False, False, False, False, True]
    # scale: a transparent pixel carries no information.
    rgba = np.zeros((1, 2, 4), dtype=np.uint8)
    rgba[0, :, :3] = 254
    rgba[0, :, 3] = [255, 0]
    scale = load_map(write_map(tmp_path, rgba, name="scale", fmt="png", extra="mode: scale\n"))
    assert scale.unknown[0].tolist() == [False, True]
    tri_png = load_map(write_map(tmp_path, rgba, name="tpng", fmt="png", extra="mode: trinary\n"))
    assert tri_png.unknown[0].tolist() == [False, False]


def test_png_and_ascii_pgm(tmp_path: Path) -> None:
    rgb = np.full((2, 3, 3), 254, dtype=np.uint8)
    rgb[1, 2] = 0
    m = load_map(write_map(tmp_path, rgb, name="rgb", fmt="png"))
    assert m.occupied[0, 2] and m.occupied.sum() == 1
    (tmp_path / "a.pgm").write_text("P2\n# plain\n3 2\n255\n0 254 254\n254 254 254\n")
    (tmp_path / "a.yaml").write_text(YAML.format(image="a.pgm", resolution=0.1, origin="[0,0,0]",
                                                 negate=0, occ=0.65, free=0.196, extra=""))
    m = load_map(tmp_path / "a.yaml")
    assert m.occupied[1, 0] and m.occupied.sum() == 1


@pytest.mark.parametrize(("change", "expected"), [
    ("image: nothere.pgm", "nothere.pgm not found"),
    ("mode: fancy", "unknown mode 'fancy'"),
    ("origin: [1, 2]", "origin must be [x, y, yaw]"),
    ("negate: 2", "negate must be 0 or 1"),
    ("resolution: -1", "resolution must be in [0.0001, 100]"),
    ("resolution: abc", "resolution must be a number"),
    ("free_thresh: 0.9", "free_thresh <= occupied_thresh"),
])
def test_bad_fields(tmp_path: Path, change: str, expected: str) -> None:
    path = write_map(tmp_path, np.full((2, 2), 254, dtype=np.uint8))
    key = change.split(":")[0]
    lines = [line for line in path.read_text().splitlines() if not line.startswith(key + ":")]
    path.write_text("\n".join([*lines, change]) + "\n")
    with pytest.raises(MapError) as error:
        load_map(path)
    assert expected in str(error.value) and str(path) in str(error.value)


def test_bad_files(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("image: [unclosed\n")
    with pytest.raises(MapError, match="not valid YAML"):
        load_map(bad)
    (tmp_path / "missing.yaml").write_text("image: x.pgm\nresolution: 0.1\n")
    with pytest.raises(MapError, match="missing field 'origin'"):
        load_map(tmp_path / "missing.yaml")
    (tmp_path / "junk.pgm").write_bytes(b"not an image")
    (tmp_path / "junk.yaml").write_text(YAML.format(image="junk.pgm", resolution=0.1,
                                                    origin="[0,0,0]", negate=0, occ=0.65,
                                                    free=0.196, extra=""))
    with pytest.raises(MapError, match="cannot read image junk.pgm"):
        load_map(tmp_path / "junk.yaml")
    with pytest.raises(MapError, match="unknown map 'atlantis'"):
        load_map("atlantis")
    with pytest.raises(MapError, match="does not exist"):
        load_map(tmp_path / "nope.yaml")


def test_message_round_trip() -> None:
    m = load_map("small")
    message = m.to_message(7)
    assert message.version == 7 and (message.width, message.height) == (m.width, m.height)
    back = OccupancyMap.from_message(type(message).decode(message.encode()))
    assert np.array_equal(back.occupied, m.occupied) and np.array_equal(back.unknown, m.unknown)
    assert back.resolution == m.resolution and back.origin[:2] == m.origin[:2]


def test_shipped_maps_match_their_description() -> None:
    assert {"office", "small"} <= set(shipped_maps())
    office = load_map("office")
    assert office.resolution <= 0.1
    assert 35 <= office.width_m <= 45 and 20 <= office.height_m <= 30
    # The narrow passage between rooms N1 and N2 (x = 8, y 19.0-19.95): about 0.95 m wide.
    column = [office.blocked(8.0, y) for y in np.arange(18.5, 20.5, 0.025)]
    opening = np.arange(18.5, 20.5, 0.025)[~np.array(column)]
    assert 0.9 <= opening.max() - opening.min() + 0.05 <= 1.0
    assert office.disc_free(8.0, 19.475, 0.25)
    # A door (N1 → corridor at x = 4) is at least 1 m wide and passable.
    assert office.disc_free(4.0, 13.6, 0.5)
    small = load_map("small")
    assert (small.width_m, small.height_m) == (10.0, 8.0)
    assert small.disc_free(6.0, 4.0, 0.5) and small.blocked(3.0, 5.5)


def test_generator_is_deterministic(tmp_path: Path) -> None:
    generate_main(["--out", str(tmp_path)])
    for name in ("office", "small"):
        for suffix in (".yaml", ".pgm"):
            shipped = (REPO / "maps" / f"{name}{suffix}").read_bytes()
            assert (tmp_path / f"{name}{suffix}").read_bytes() == shipped


@pytest.mark.skipif(not PUBLIC_MAPS.is_dir(), reason="public benchmark maps not available")
@pytest.mark.parametrize(("name", "size"), [("warehouse", (1006, 1674)), ("depot", (604, 307)),
                                            ("tb3_sandbox", (384, 384)),
                                            ("map_circular", (384, 384))])
def test_public_maps_load(name: str, size: tuple[int, int]) -> None:
    m = load_map(PUBLIC_MAPS / f"{name}.yaml")
    assert (m.width, m.height) == size
    assert m.occupied.any() and (~m.occupied & ~m.unknown).any()


@pytest.mark.skipif(not PUBLIC_MAPS.is_dir(), reason="public benchmark maps not available")
def test_public_map_with_missing_image_names_it() -> None:
    # empty_room.yaml names "empty.pgm", which the public set does not contain.
    with pytest.raises(MapError, match=r"empty_room\.yaml: image empty\.pgm not found"):
        load_map(PUBLIC_MAPS / "empty_room.yaml")
