"""BARN benchmark: the navigation stack over the 300 BARN worlds with the published protocol,
at the Jackal's size, beside DWA's published figures.

    python -m benchmarks.barn_bench [--every N | --only I ... | --sample N --seed S --held-out K]
                                    [--radius 0.22 | --jackal] [--delay S] [--paper] [--no-map]
                                    [--write-scenarios DIR]

Each world runs in the in-process loop (harness.local: the real schemas and hierarchy, the
simulation in lockstep; deterministic, ~60× real time): start 2.175 m before the obstacle
field's first column (the data's column −14.5), goal 10 m straight ahead, success = within
1 m of the goal without any contact within 100 s, time = until first within 1 m, score =
success · OT / clip(T, 2·OT, 8·OT) with OT = the reference path (start → path cells → goal)
at 2 m/s. The robot is a disc of radius 0.22 m standing in for the 0.508 × 0.430 m Jackal
(``--radius``), or with ``--jackal`` the 0.46 × 0.42 m rectangle of BARN's navigation stack
(``robot.footprint``: the simulator's body, the planner's inflation, VFF's rectangle and
guard, the clearances all use the polygon); the map is known (the cylinders are in the
planner's map) unless ``--no-map``: the published protocol, the planner's map holds the
arena's side walls only and the cylinders are seen only by the laser (a scenario's
``known_map:`` in jde-eval's files).

Prints a line per world (outcome, time, OT, score, the drivers' shares), the figures per
band of difficulty (BARN's worlds are ranked: 0-99 easy, 100-199 medium, 200-299 hard),
then success, collision and timeout rates (timeout = not there within 100 s, including runs
Navigation gave up as stuck) and the mean score, beside DWA's published 0.88 / 0.05 / 0.07 / 0.17
(Perille et al. 2020, 500 runs on 50 worlds). ``--paper`` also runs the paper's hierarchy
(Follow-Gradient and VFF only) in the same run, as a baseline. ``--write-scenarios DIR``
writes the maps and a jde-eval scenario file (``DIR/barn.yaml``) instead, to run the
worlds on the multi-process stack.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.barn_worlds import (
    BANDS,
    JACKAL,
    JACKAL_FOOTPRINT,
    JACKAL_RADIUS,
    SUCCESS_RADIUS,
    TIME_LIMIT,
    BarnWorld,
    load_worlds,
    robot_section,
    write_map,
    write_scenarios,
)
from evaluation.records import format_run
from harness.local import LocalRuntime
from harness.local_stack import navigate
from navigation.run_metrics import barn_score

DWA = {"success": 0.88, "collision": 0.05, "timeout": 0.07, "score": 0.17}
PAPER = {
    "navigation": ["drivers=follow-gradient,vff", "priority=vff,follow-gradient",
                   "perception=", "replan_after_s=1000000000"],
    "build-gradient": ["obstacle_influence=0.6", "obstacle_peak=0.5"],
    "follow-gradient": ["lookahead_m=0.0", "turn_accel=0.0"],
    "vff": ["ignore_mapped=false", "detour=false", "lookahead_m=0.0", "way_reach=0.0",
            "arc_guard=false", "security_front_min_reach=0.95", "way_margin=0.0"],
}
"""The paper's hierarchy and algorithms, as landed before this work: Navigation's actuation
children are Follow-Gradient (the 5×5 vicinity) and VFF (every echo counts, the repulsion's
push, a fixed rectangle); no tracking, give-way, recovery or replanning."""


@dataclass
class Outcome:
    index: int
    success: bool
    collision: bool
    time_s: float  # s until first within SUCCESS_RADIUS (or the end of the run)
    optimal_s: float
    score: float
    reason: str  # Navigation's phase/reason, "collision" or "late"
    shares: dict[str, float]  # driver → share of the samples
    wall_s: float
    clearance: float  # m, least room from the body's edge to a laser echo over the run


def run_world(runtime: LocalRuntime, world: BarnWorld, maps: Path, no_map: bool = False
              ) -> Outcome:
    began = time.perf_counter()
    known = str(write_map(world, maps, arena_only=True)) if no_map else ""
    run = navigate(runtime, str(write_map(world, maps)), world.start, world.goal, TIME_LIMIT,
                   known_map=known)
    xy, stamps = run.xy, np.array([p.stamp for p in run.poses])
    near = np.flatnonzero(np.hypot(*(xy - world.goal).T) <= SUCCESS_RADIUS)
    start = stamps[0] if len(stamps) else 0.0
    time_s = float(stamps[near[0]] - start) if len(near) else run.status.elapsed_s
    collision = bool(run.collisions) and (not len(near) or run.collisions[0].stamp
                                           <= stamps[near[0]])
    success = bool(len(near)) and not collision and time_s <= TIME_LIMIT
    reason = "collision" if collision else (
        "" if success else (run.status.reason or run.status.phase or "late"))
    owners = Counter(run.owners)
    total = max(1, sum(owners.values()))
    return Outcome(world.index, success, collision, time_s, world.optimal_time,
                   barn_score(success, time_s, world.optimal_time), reason,
                   {name: count / total for name, count in owners.items()},
                   time.perf_counter() - began,
                   run.min_clearance())


def summary(outcomes: list[Outcome]) -> dict[str, float]:
    n = max(1, len(outcomes))
    success = sum(o.success for o in outcomes) / n
    collision = sum(o.collision for o in outcomes) / n
    return {"success": success, "collision": collision,
            "timeout": max(0.0, 1.0 - success - collision),
            "score": float(np.mean([o.score for o in outcomes])) if outcomes else 0.0}


def run_all(worlds: list[BarnWorld], radius: float, delay: float, maps: Path,
            overrides: dict[str, list[str]] | None = None, verbose: bool = True,
            no_map: bool = False, footprint: list[list[float]] | None = None) -> list[Outcome]:
    runtime = LocalRuntime.registered(overrides=overrides, traces=maps / "traces",
                                      robot=robot_section(radius, footprint),
                                      command_delay_s=delay)
    outcomes = []
    for world in worlds:
        outcome = run_world(runtime, world, maps, no_map)
        outcomes.append(outcome)
        if verbose:
            shares = " ".join(f"{name}={share:.2f}" for name, share in
                              sorted(outcome.shares.items()) if name not in ("", "runtime"))
            print(format_run(f"world {outcome.index}", outcome.success, outcome.reason,
                             outcome.time_s, outcome.score, outcome.clearance, outcome.wall_s,
                             f"OT {outcome.optimal_s:4.2f} s") + f"  {shares}", flush=True)
    return outcomes


def print_bands(outcomes: list[Outcome], clearance: float) -> None:
    """Success, contacts, near misses (below ``clearance`` m), T / OT and score per band."""
    for band, low, high in BANDS:
        some = [o for o in outcomes if low <= o.index < high]
        if not some:
            continue
        ok = [o for o in some if o.success]
        row = summary(some)
        ratio = np.mean([o.time_s / o.optimal_s for o in ok]) if ok else math.nan
        print(f"  {band:7} {len(some):3d} worlds: success {row['success']:.3f}  contact "
              f"{sum(o.collision for o in some)}  near misses "
              f"{sum(o.clearance < clearance for o in some)}  least clearance "
              f"{min(o.clearance for o in some):6.3f} m  T/OT {ratio:.2f}  "
              f"score {row['score']:.3f}")


def print_table(rows: dict[str, dict[str, float]], count: int) -> None:
    print(f"\n{'BARN, ' + str(count) + ' worlds':34} {'success':>8} {'collision':>9} "
          f"{'timeout':>8} {'score':>7}")
    for name, row in rows.items():
        print(f"{name:34} {row['success']:8.3f} {row['collision']:9.3f} {row['timeout']:8.3f} "
              f"{row['score']:7.3f}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="barn_bench", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog=__doc__.split("\n\n", 2)[2])
    parser.add_argument("--every", type=int, default=1, metavar="N",
                        help="run every N-th world (default 1: all 300)")
    parser.add_argument("--only", type=int, nargs="+", metavar="I", help="these worlds only")
    parser.add_argument("--sample", type=int, metavar="N",
                        help="N worlds drawn at random (with --seed), in index order")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of --sample (default %(default)s)")
    parser.add_argument("--held-out", type=int, default=0, metavar="K",
                        help="--sample never draws a world whose index is a multiple of K "
                             "(e.g. 5: held out from sets tuned on with --every 5 or 10)")
    parser.add_argument("--radius", type=float, default=JACKAL_RADIUS,
                        help=f"robot radius, m (default {JACKAL_RADIUS}: the disc standing in "
                             f"for the {JACKAL[0]} × {JACKAL[1]} m Jackal)")
    parser.add_argument("--jackal", action="store_true",
                        help="the robot is the 0.46 × 0.42 m rectangle (robot.footprint), "
                             "not the disc")
    parser.add_argument("--delay", type=float, default=0.0,
                        help="motor command delay, sim s (default 0), like the transport's")
    parser.add_argument("--paper", action="store_true",
                        help="also run the paper's hierarchy (Follow-Gradient + VFF) as a "
                             "baseline in the same run")
    parser.add_argument("--clearance", type=float, default=0.05,
                        help="m: a run closer than this to a cylinder is a near miss "
                             "(default %(default)s, robot.clearance)")
    parser.add_argument("--no-map", action="store_true",
                        help="the published protocol: the planner's map holds the arena only, "
                             "the cylinders are seen only by the laser")
    parser.add_argument("--write-scenarios", type=Path, metavar="DIR",
                        help="write the maps and DIR/barn.yaml for jde-eval, run nothing")
    parser.add_argument("-q", "--quiet", action="store_true", help="no line per world")
    args = parser.parse_args(argv)
    if args.every < 1 or not args.radius > 0 or args.delay < 0 or (
            args.sample is not None and args.sample < 1) or args.held_out < 0:
        parser.error("need --every >= 1, --sample >= 1, --held-out >= 0, --radius > 0 and "
                     "--delay >= 0")
    footprint = JACKAL_FOOTPRINT if args.jackal else None
    try:
        worlds = load_worlds()
    except FileNotFoundError as error:
        print(f"barn_bench: {error}", file=sys.stderr)
        return 2
    if args.only:
        bad = [i for i in args.only if not 0 <= i < len(worlds)]
        if bad:
            parser.error(f"no world {bad[0]} (0..{len(worlds) - 1})")
        worlds = [worlds[i] for i in args.only]
    elif args.sample:
        pool = [w for w in worlds if not args.held_out or w.index % args.held_out]
        picked = np.random.default_rng(args.seed).choice(len(pool), min(args.sample,
                                                                       len(pool)), False)
        worlds = [pool[i] for i in sorted(picked)]
    else:
        worlds = worlds[::args.every]
    if args.write_scenarios:
        written = write_scenarios(worlds, args.write_scenarios, args.radius, args.no_map,
                                  footprint)
        print(f"wrote {written}")
        return 0
    rows: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory(prefix="barn-") as scratch:
        maps = Path(scratch)
        began = time.perf_counter()
        body = f"footprint {JACKAL_FOOTPRINT}" if args.jackal else f"radius {args.radius} m"
        print(f"== jde-nav, {len(worlds)} worlds ({' '.join(str(w.index) for w in worlds)}), "
              f"{body}, delay {args.delay} s, "
              + ("no prior map" if args.no_map else "the map known"))
        ours = run_all(worlds, args.radius, args.delay, maps, verbose=not args.quiet,
                       no_map=args.no_map, footprint=footprint)
        rows["jde-nav"] = summary(ours)
        wall = time.perf_counter() - began
        if args.paper:
            print("== the paper's hierarchy (Follow-Gradient + VFF)")
            rows["paper's schemas as landed (same run)"] = summary(
                run_all(worlds, args.radius, args.delay, maps, PAPER, not args.quiet,
                        args.no_map, footprint))
    rows["DWA, published (50 worlds)"] = DWA
    print_table(rows, len(worlds))
    failed = Counter(o.reason for o in ours if not o.success)
    if failed:
        print("failures: " + ", ".join(f"{reason or '?'} {count}"
                                       for reason, count in failed.most_common()))
    mean_t = np.mean([o.time_s / o.optimal_s for o in ours if o.success]) if any(
        o.success for o in ours) else math.nan
    print(f"successful runs: mean T / OT {mean_t:.2f}; {wall:.0f} s wall for jde-nav")
    clearances = [o.clearance for o in ours]
    print(f"least clearance {min(clearances):.3f} m; near misses (below {args.clearance:g} m) "
          f"{sum(c < args.clearance for c in clearances)} of {len(ours)}")
    print("per band:")
    print_bands(ours, args.clearance)
    return 0


if __name__ == "__main__":
    sys.exit(main())
