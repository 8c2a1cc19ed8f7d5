"""MovingAI grid benchmark: our wave's distance / the scenarios' optimal length.

Reads ``.map`` / ``.scen`` files from the shared benchmark data (../shared/benchmarks/movingai
relative to the repo root, or $JDE_BENCHMARKS_DIR/movingai). The optimal lengths are
8-connected with √2 diagonals and no corner cutting, so an any-angle wave should come out
at or slightly below 1.

    python benchmarks/movingai.py [--max-per-file N]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from jde_runtime.config.params import node_params
from navigation.gradient import target_field, warm_up
from schemas.body import planner_params

PASSABLE = set(".G")


def benchmarks_dir() -> Path:
    """$JDE_BENCHMARKS_DIR, else ../shared/benchmarks relative to the repo root."""
    env = os.environ.get("JDE_BENCHMARKS_DIR")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1].parent / "shared" / "benchmarks"


def read_map(path: Path) -> np.ndarray:
    """bool (H, W) passable grid of a MovingAI ``.map``, row 0 at the TOP (file order)."""
    lines = path.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip() == "map") + 1
    height = int(next(line.split()[1] for line in lines if line.startswith("height")))
    rows = [line.rstrip("\n") for line in lines[start:start + height]]
    return np.array([[ch in PASSABLE for ch in row] for row in rows], bool)


def read_scen(path: Path) -> list[tuple[str, int, int, int, int, float]]:
    """(map name, start x, start y, goal x, goal y, optimal length) per scenario line."""
    out = []
    for line in path.read_text().splitlines()[1:]:
        parts = line.split("\t")
        if len(parts) >= 9:
            out.append((parts[1], int(parts[4]), int(parts[5]), int(parts[6]), int(parts[7]),
                        float(parts[8])))
    return out


def ratios(scen: Path, limit: int | None) -> np.ndarray:
    """Our distance / optimal for the scenarios of one ``.scen`` file (the first ``limit``)."""
    base = planner_params(node_params("build-gradient"))
    params = dataclasses.replace(base, robot_radius=0.0, stop_at_start=True, stop_margin=1.0)
    cases = read_scen(scen)[:limit]
    grids: dict[str, np.ndarray] = {}
    result = []
    for name, sx, sy, gx, gy, optimal in cases:
        if optimal <= 0:
            continue
        if name not in grids:
            grids[name] = read_map(scen.parent / name)[::-1].copy()  # row 0 at the bottom
        passable = grids[name]
        h = passable.shape[0]
        start = (sx + 0.5, h - 1 - sy + 0.5)
        goal = (gx + 0.5, h - 1 - gy + 0.5)
        target = target_field(passable, 1.0, (0.0, 0.0), goal, params, start)
        result.append(float(target[h - 1 - sy, sx]) / optimal)
    return np.array(result)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--max-per-file", type=int, default=None, metavar="N",
                        help="use only the first N scenarios of each .scen file (default all)")
    args = parser.parse_args(argv)
    folder = benchmarks_dir() / "movingai"
    scens = sorted(folder.glob("*.scen"))
    if not scens:
        print(f"no .scen files under {folder}: skipped")
        return
    print(f"numba kernels compile/cache load: {warm_up() * 1000:.0f} ms")
    print(f"{'scenario file':34s} {'n':>5s} {'mean':>8s} {'best':>8s} {'worst':>8s} "
          f"{'>1.001':>7s}")
    everything = []
    began = time.perf_counter()
    for scen in scens:
        r = ratios(scen, args.max_per_file)
        everything.append(r)
        print(f"{scen.name:34s} {len(r):5d} {r.mean():8.4f} {r.min():8.4f} {r.max():8.4f} "
              f"{int((r > 1.001).sum()):7d}")
    r = np.concatenate(everything)
    print(f"{'all':34s} {len(r):5d} {r.mean():8.4f} {r.min():8.4f} {r.max():8.4f} "
          f"{int((r > 1.001).sum()):7d}")
    print(f"(our distance / optimal 8-connected length; {time.perf_counter() - began:.1f} s)")


if __name__ == "__main__":
    main()
