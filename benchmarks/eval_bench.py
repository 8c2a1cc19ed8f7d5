"""Evaluation throughput: jde-eval in lockstep over 30 BARN worlds (every tenth of the 300)
with 1 and with 2 workers, and the planner's whole-field time on warehouse against
scikit-fmm and scikit-image, all in the same run.

    python benchmarks/eval_bench.py [--every 10] [--workers 1 2] [--repeat 3]

Prints, per worker count: wall time (stack start-up included), scenarios per minute, sim
seconds evaluated per wall second (the records' time_s summed), how many arrived; then the
planner line (×N = the peer's time / ours, > 1: we are faster). The robot is a 0.22 m disc
(the BARN Jackal's stand-in: the scenario file's robot, which the planner inflates by its
margin). Also the machine's core count and load average before and after, since the machine
may be shared: run it twice.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks import movingai
from benchmarks.barn_worlds import JACKAL_RADIUS, load_worlds, write_scenarios
from benchmarks.planner_bench import compare
from jde_runtime.config.params import node_params
from maps import load_map
from navigation.gradient import warm_up
from schemas.body import planner_params

REPO = Path(__file__).resolve().parents[1]
def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


def evaluate(scenarios: Path, workers: int, out: Path) -> tuple[float, list]:
    began = time.perf_counter()
    result = subprocess.run(
        [sys.executable, "-m", "evaluation.evaluate", str(scenarios), "--json", str(out),
         "--workers", str(workers)],
        cwd=out.parent, env=dict(os.environ, PYTHONPATH=str(REPO)), capture_output=True,
        text=True)
    wall = time.perf_counter() - began
    if result.returncode != 0:
        sys.exit(f"jde-eval failed ({result.returncode}): {result.stderr[-2000:]}")
    return wall, json.loads(out.read_text())


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--every", type=int, default=10, help="every Nth BARN world (10: 30)")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeat", type=int, default=3, help="planner timings (best kept)")
    args = parser.parse_args(argv)
    print(load())
    with tempfile.TemporaryDirectory(prefix="eval-bench-") as scratch:
        directory = Path(scratch)
        worlds = load_worlds()[::args.every]
        scenarios = write_scenarios(worlds, directory, JACKAL_RADIUS)
        print(f"{len(worlds)} BARN worlds, jde-eval in lockstep (its default)")
        records_by_workers = {}
        for workers in args.workers:
            wall, records = evaluate(scenarios, workers, directory / f"w{workers}.json")
            records_by_workers[workers] = records
            sim = sum(r["time_s"] for r in records)
            reached = sum(r["reached"] for r in records)
            print(f"  {workers} worker(s): {wall:6.1f} s wall, "
                  f"{len(records) / wall * 60:5.1f} scenarios/min, "
                  f"{sim / wall:5.2f} sim s per wall s ({sim:.0f} sim s), "
                  f"{reached}/{len(records)} reached; {load()}")
        counts = list(records_by_workers)
        if len(counts) > 1:
            same = all(records_by_workers[n] == records_by_workers[counts[0]] for n in counts)
            print(f"  records identical across worker counts: {same}")
    planner = dataclasses.replace(planner_params(node_params("build-gradient")),
                                  robot_radius=0.0, stop_at_start=False)
    print(f"planner (numba load {warm_up() * 1000:.0f} ms, not in the figures):")
    warehouse = load_map(str(movingai.benchmarks_dir() / "maps" / "warehouse.yaml"))
    compare("warehouse", ~warehouse.solid, warehouse.resolution, args.repeat, planner)
    print(load())


if __name__ == "__main__":
    main()
