"""DynaBARN-style worlds (Nair et al. 2022's bands): a 20 m route across an open 26 × 14 m
arena among cylinders of radius 0.5 m on looping waypoint paths, seeded, written as a
``jde-eval`` scenario file; optionally run in the in-process loop, with a summary per band.

    python -m benchmarks.dynabarn --write DIR [--seed S] [--per-band N] [--radius R]
    python -m benchmarks.dynabarn --run [--seed S] [--per-band N] [--bands easy,hard]
    python -m benchmarks.dynabarn --summary OUT.json     # a jde-eval output, per band

Bands (movers, speed): easy 5–14 at 0.50–0.95 m/s, medium 15–19 at 1.0–1.45 m/s, hard
20–24 at 1.5–1.95 m/s. Each mover loops through three waypoints drawn in the arena (0.5 m
from the walls at least), starting 3 m from the robot at least. The robot starts at (3, 7)
heading +x, the goal is (23, 7); success = within 0.5 m of it without contact within 60 s;
the score's optimal time is the straight 20 m at 2 m/s (10 s). The map holds the arena's
walls only: the movers are seen by the laser. World i of a band draws from
``numpy.random.default_rng((seed, band, i))``: a set is the same for the same seed.

``--run`` runs the set in the in-process loop (harness.local: the real schemas and
hierarchy, lockstep, no transport) and prints one line per world and the summary per band
(:mod:`evaluation.records`: success, clean = success without a near miss below
``robot.clearance``, contacts, contacts while standing, near misses, time, score), beside the
DynaBARN paper's DWA success per band.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.barn_worlds import JACKAL_RADIUS, write_solid_map
from jde_runtime.config.params import node_params
from jde_runtime.config.robot_body import ROBOT_NODE

ARENA = (26.0, 14.0)  # m
RESOLUTION = 0.05  # m per cell
WALL = 0.1  # m, thickness of the arena's walls
START = (3.0, 7.0, 0.0)  # m, m, rad
GOAL = (23.0, 7.0)  # m
MOVER_RADIUS = 0.5  # m
WALL_MARGIN = 0.5  # m between a mover's edge and a wall, at least
START_KEEP_OUT = 3.0  # m between a mover's first waypoint and the robot's start
WAYPOINTS = 3
TIMEOUT_S = 60.0  # s
SUCCESS_RADIUS = 0.5  # m
OPTIMAL_TIME_S = math.dist(START[:2], GOAL) / 2.0  # s: 20 m at 2 m/s
BANDS = {  # name: (fewest movers, most movers, slowest m/s, fastest m/s)
    "easy": (5, 14, 0.50, 0.95),
    "medium": (15, 19, 1.00, 1.45),
    "hard": (20, 24, 1.50, 1.95),
}
BAND_INDEX = {name: index for index, name in enumerate(BANDS)}
DWA_SUCCESS = {"easy": 0.78, "medium": 0.43, "hard": 0.17}  # the DynaBARN paper's DWA


def arena_cells() -> np.ndarray:
    """bool (H, W), row 0 at the bottom: the arena's walls."""
    width, height = (round(side / RESOLUTION) for side in ARENA)
    wall = round(WALL / RESOLUTION)
    solid = np.zeros((height, width), bool)
    solid[:wall, :] = solid[-wall:, :] = True
    solid[:, :wall] = solid[:, -wall:] = True
    return solid


def movers(band: str, index: int, seed: int) -> list[dict]:
    """The movers of world ``index`` of ``band`` (scenario-file entries)."""
    fewest, most, slowest, fastest = BANDS[band]
    rng = np.random.default_rng((seed, BAND_INDEX[band], index))
    low = WALL + WALL_MARGIN + MOVER_RADIUS
    high = np.array(ARENA) - low
    entries = []
    for number in range(int(rng.integers(fewest, most + 1))):
        while True:
            points = rng.uniform(low, high, size=(WAYPOINTS, 2))
            if math.dist(points[0], START[:2]) >= START_KEEP_OUT:
                break
        entries.append({"circle": MOVER_RADIUS,
                        "path": [[round(float(x), 3), round(float(y), 3)] for x, y in points],
                        "speed": round(float(rng.uniform(slowest, fastest)), 3), "loop": True,
                        "name": f"m{number}"})
    return entries


def scenarios(seed: int, per_band: int, bands: list[str], map_file: str) -> list[dict]:
    return [{"name": f"dynabarn-{band}-{index:02d}", "band": band, "map": map_file,
             "start": list(START), "goal": list(GOAL), "timeout_s": TIMEOUT_S,
             "success_radius": SUCCESS_RADIUS, "optimal_time_s": OPTIMAL_TIME_S,
             "obstacles": movers(band, index, seed)}
            for band in bands for index in range(per_band)]


def write(directory: Path, seed: int, per_band: int, radius: float,
          bands: list[str] | None = None) -> Path:
    """``directory/dynabarn.yaml`` and its arena map; the scenario file's path."""
    arena = write_solid_map(arena_cells(), "dynabarn_arena", directory, RESOLUTION)
    entries = scenarios(seed, per_band, bands or list(BANDS), arena.name)
    path = directory / "dynabarn.yaml"
    text = yaml.safe_dump({"robot": {"radius": radius}, "scenarios": entries},
                          sort_keys=False, default_flow_style=None)
    path.write_text(f"# DynaBARN-style worlds (benchmarks/dynabarn.py --seed {seed} "
                    f"--per-band {per_band}): jde-eval {path.name} --json dynabarn.json\n"
                    + text)
    return path


def run_local(path: Path, overrides: dict[str, list[str]] | None = None) -> list[dict]:
    from evaluation.records import format_run
    from harness.local import LocalRuntime
    from harness.local_eval import evaluate_local
    from simulator.scenario import load_scenarios

    scenario_set = load_scenarios(path)
    runtime = LocalRuntime.registered(overrides=overrides, traces=path.parent / "traces",
                                      robot=scenario_set.robot)
    records = []
    for scenario in scenario_set.scenarios:
        began = time.perf_counter()
        item = evaluate_local(runtime, scenario)
        records.append(item)
        contacts = f"contacts {item['collisions']:2d} (standing {item['collisions_standing']})"
        print(format_run(item["name"], item["reached"] and not item["collisions"],
                         item["reason"], item["time_s"], item["score"], item["min_clearance_m"],
                         time.perf_counter() - began, contacts), flush=True)
    return records


def report(records: list[dict], clearance: float) -> None:
    from evaluation.records import format_summary, summarize

    rows = summarize(records, clearance)
    print(format_summary(rows, clearance))
    for row in rows:
        if row["band"] in DWA_SUCCESS:
            print(f"{row['band']:10} success without contact {row['success'] / row['n']:.2f}, "
                  f"clean {row['clean'] / row['n']:.2f}  (DWA, published: "
                  f"{DWA_SUCCESS[row['band']]:.2f})")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="dynabarn", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog=__doc__.split("\n\n", 1)[1])
    action = parser.add_mutually_exclusive_group(required=True)
    action.add_argument("--write", type=Path, metavar="DIR", help="write the set to DIR")
    action.add_argument("--run", action="store_true", help="run the set in-process")
    action.add_argument("--summary", type=Path, metavar="OUT.json",
                        help="summarise a jde-eval output per band")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--per-band", type=int, default=10, metavar="N")
    parser.add_argument("--bands", default=",".join(BANDS), help="comma-separated")
    parser.add_argument("--radius", type=float, default=JACKAL_RADIUS, help="robot radius, m")
    parser.add_argument("--json", type=Path, metavar="OUT.json", help="with --run: the records")
    parser.add_argument("--set", action="append", default=[], metavar="SCHEMA:KEY=VALUE",
                        help="with --run: a schema parameter (repeatable), e.g. "
                             "give-way:threat_margin=0.8")
    args = parser.parse_args(argv)
    bands = [band for band in args.bands.split(",") if band]
    if not bands or any(band not in BANDS for band in bands) or args.per_band < 1:
        parser.error(f"--bands from {', '.join(BANDS)}; --per-band >= 1")
    clearance = float(node_params(ROBOT_NODE)["clearance"])
    if args.summary:
        report(json.loads(args.summary.read_text()), clearance)
        return 0
    if args.write:
        print(f"wrote {write(args.write, args.seed, args.per_band, args.radius, bands)}")
        return 0
    overrides: dict[str, list[str]] = {}
    for item in args.set:
        schema, _, value = item.partition(":")
        if not schema or "=" not in value:
            parser.error(f"--set {item!r}: expected SCHEMA:KEY=VALUE")
        overrides.setdefault(schema, []).append(value)
    with tempfile.TemporaryDirectory(prefix="dynabarn-") as scratch:
        began = time.perf_counter()
        print(f"== DynaBARN-style, seed {args.seed}, {args.per_band} per band, radius "
              f"{args.radius} m, in-process loop" + (f", {' '.join(args.set)}" if args.set else ""))
        records = run_local(write(Path(scratch), args.seed, args.per_band, args.radius, bands),
                            overrides)
    if args.json:
        args.json.write_text(json.dumps(records, indent=2) + "\n")
    report(records, clearance)
    print(f"{time.perf_counter() - began:.0f} s wall")
    return 0


if __name__ == "__main__":
    sys.exit(main())
