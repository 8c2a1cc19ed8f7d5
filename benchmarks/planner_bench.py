"""Planner benchmark: our whole-field wave vs scikit-fmm and scikit-image on the same grid.

For each grid (warehouse from the shared benchmark maps, our indoor map ``office``, and
random 10 %-obstacle squares) the wave is grown over the whole reachable map from one goal
and timed (best of --repeat runs) against ``skfmm.travel_time`` and
``skimage.graph.MCP_Geometric.find_costs`` on the same passable cells; ratios > 1 mean we
are faster. Also times the whole plan (obstacle field + wave + route) and prints the numba
compile/cache-load time apart. Then runs the MovingAI accuracy (benchmarks/movingai.py).

    python benchmarks/planner_bench.py [--repeat N] [--max-scenarios N]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks import movingai
from jde_runtime.config.params import node_params
from maps import MapError, load_map
from navigation.gradient import GradientParams, plan_gradient, target_field, warm_up
from schemas.body import planner_params


def best_of(repeat: int, *runs: Callable[[], object]) -> list[tuple[float, object]]:
    """(best time s, last result) of each of ``runs``, timed in turns (one of each per round),
    so a load that comes and goes weighs on all of them alike."""
    times: list[list[float]] = [[] for _ in runs]
    results: list[object] = [None] * len(runs)
    for _ in range(repeat):
        for index, run in enumerate(runs):
            began = time.perf_counter()
            results[index] = run()
            times[index].append(time.perf_counter() - began)
    return [(min(spent), result) for spent, result in zip(times, results, strict=True)]


def central_free_cell(passable: np.ndarray) -> tuple[int, int]:
    rows, cols = np.nonzero(passable)
    h, w = passable.shape
    i = int(np.argmin((rows - h / 2) ** 2 + (cols - w / 2) ** 2))
    return int(rows[i]), int(cols[i])


def far_free_cell(distance: np.ndarray) -> tuple[int, int]:
    finite = np.where(np.isfinite(distance), distance, -1)
    return tuple(int(i) for i in np.unravel_index(np.argmax(finite), finite.shape))


def compare(name: str, passable: np.ndarray, resolution: float, repeat: int,
            params: GradientParams) -> None:
    import skfmm
    from skimage.graph import MCP_Geometric

    goal_rc = central_free_cell(passable)
    goal = ((goal_rc[1] + 0.5) * resolution, (goal_rc[0] + 0.5) * resolution)
    def field() -> np.ndarray:
        return target_field(passable, resolution, (0.0, 0.0), goal, params)

    def fmm() -> np.ndarray:
        phi = np.ones(passable.shape)
        phi[goal_rc] = -1.0
        return skfmm.travel_time(np.ma.MaskedArray(phi, ~passable), np.ones(passable.shape),
                                 dx=resolution)

    def mcp() -> np.ndarray:
        costs = np.where(passable, 1.0, np.inf)
        cumulative, _ = MCP_Geometric(costs).find_costs([goal_rc])
        return cumulative * resolution

    (ours_s, ours), (fmm_s, fmm_t), (mcp_s, _) = best_of(repeat, field, fmm, mcp)
    reached = np.isfinite(ours)
    start_rc = far_free_cell(ours)
    start = ((start_rc[1] + 0.5) * resolution, (start_rc[0] + 0.5) * resolution)
    occupied = ~passable
    [(plan_s, plan)] = best_of(repeat, lambda: plan_gradient(occupied, resolution, (0.0, 0.0),
                                                             start, goal, params))
    fmm_values = np.ma.filled(fmm_t, np.nan)
    both = reached & np.isfinite(fmm_values) & (fmm_values > 1.0)
    rel = np.abs(ours[both] - fmm_values[both]) / fmm_values[both]
    print(f"{name:22s} {passable.size / 1e6:6.2f}M  ours {ours_s * 1000:7.1f} ms | "
          f"skfmm {fmm_s * 1000:7.1f} ms (×{fmm_s / ours_s:4.2f}) | "
          f"MCP {mcp_s * 1000:7.1f} ms (×{mcp_s / ours_s:4.2f}) | "
          f"whole plan {plan_s * 1000:7.1f} ms, route {plan.route_length_m:6.1f} m | "
          f"vs skfmm mean {rel.mean() * 100:.2f} %")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per timing (best kept)")
    parser.add_argument("--max-scenarios", type=int, default=None, metavar="N",
                        help="MovingAI scenarios per .scen file (default all)")
    args = parser.parse_args(argv)
    base = planner_params(node_params("build-gradient"))
    params = dataclasses.replace(base, robot_radius=0.0, stop_at_start=False)
    print(f"numba kernels compile/cache load: {warm_up() * 1000:.0f} ms (not in the figures)")
    print("whole field from one goal; ×N = peer time / our time (> 1: we are faster)")
    grids = []
    warehouse = movingai.benchmarks_dir() / "maps" / "warehouse.yaml"
    for label, source in (("warehouse", str(warehouse)), ("office (ours)", "office")):
        try:
            grid = load_map(source)
            grids.append((label, ~grid.solid, grid.resolution))
        except MapError as error:
            print(f"{label}: skipped ({error})")
    rng = np.random.default_rng(0)
    for n in (400, 800):
        grids.append((f"random 10% {n}²", rng.random((n, n)) >= 0.1, 0.05))
    for label, passable, resolution in grids:
        compare(label, passable, resolution, args.repeat, params)
    print()
    movingai.main([] if args.max_scenarios is None else ["--max-per-file",
                                                         str(args.max_scenarios)])


if __name__ == "__main__":
    main()
