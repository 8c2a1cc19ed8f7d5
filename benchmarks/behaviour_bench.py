"""Behaviour benchmark: the navigation stack (jde-runtime, jde-sim, four schema processes)
over a set of office scenarios, then the paper's Figs. 7-9 ablation.

    python -m benchmarks.behaviour_bench [--rate 5] [--scenarios FILE] [--only NAME ...]
                                         [--no-ablation] [--local [--delay S]]

With ``--local`` everything runs in the in-process loop (harness.local: the same schemas
and hierarchy, the simulation in lockstep, no Zenoh): deterministic and far faster, so the
ablation covers every scenario; ``--delay`` adds a motor command delay (sim s) like the
transport's.

Prints, per scenario: outcome, time to goal (sim s), path length / reference route length,
mean and peak speed (paper: 1.3 m/s mean, 1.8 m/s peaks), minimum clearance (nearest laser
echo minus the robot radius), share of driving time under VFF, collisions; then the success
rate. The ablation (5×5 vs 3×3 vicinity, drive control on/off, speed control on/off; each
variant a fresh stack with the override on Follow-Gradient and VFF) prints the mean
deviation from the reference route and the overshoot at the goal.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import zenoh

from harness.local import LocalRuntime
from harness.local_stack import navigate
from harness.processes import Processes, free_port
from harness.stack import StackClient, StackTimeout, start_stack
from jde_runtime.transport.zenoh_session import ZenohSettings, make_config
from maps import load_map
from navigation.gradient import clearance
from navigation.run_metrics import RunFigures, overshoot, run_figures
from simulator.movers import MoverPath
from simulator.scenario import Scenario, ScenarioError, load_scenarios

ROBOT = "bench"
DEFAULT_SCENARIOS = Path(__file__).with_name("behaviour_scenarios.yaml")
ABLATION_SCENARIOS = ("close", "medium")
VARIANTS = {  # name → overrides applied to follow-gradient and vff
    "5x5, drive+speed control": [],
    "3x3 vicinity": ["vicinity=3"],
    "no drive control": ["drive_control=false"],
    "no speed control": ["speed_control=false"],
}


@dataclass
class Result:
    scenario: str
    phase: str
    reason: str
    figures: RunFigures | None
    clearance: float  # m
    collisions: int
    overshoot: float  # m
    wall_clearance: float = math.nan  # m, robot edge to the map's obstacles
    mover_gap: float = math.nan  # m, robot edge to the nearest mover's edge


def wall_clearance(scenario: Scenario, xy: np.ndarray, radius: float) -> float:
    """m between the robot's edge and the nearest obstacle of the map over the run."""
    occupancy = load_map(scenario.map_path)
    distance = clearance(occupancy.solid, occupancy.resolution)
    cols = np.clip(((xy[:, 0] - occupancy.origin[0]) / occupancy.resolution).astype(int), 0,
                   occupancy.width - 1)
    rows = np.clip(((xy[:, 1] - occupancy.origin[1]) / occupancy.resolution).astype(int), 0,
                   occupancy.height - 1)
    return float(distance[rows, cols].min()) - radius if len(xy) else math.nan


def mover_gap(scenario: Scenario, stamps: np.ndarray, xy: np.ndarray, radius: float) -> float:
    """m between the robot's edge and the nearest mover's edge over the run (inf: none)."""
    gap = math.inf
    for spec in scenario.obstacles:
        path = MoverPath(spec.path, spec.speed, spec.loop)
        where = np.array([path.at(t) for t in stamps])
        if spec.shape == "circle":
            d = np.hypot(*(xy - where[:, :2]).T) - spec.size[0]
        else:  # the distance to the rotated box
            c, s = np.cos(where[:, 2]), np.sin(where[:, 2])
            dx, dy = xy[:, 0] - where[:, 0], xy[:, 1] - where[:, 1]
            local = np.abs(np.column_stack((c * dx + s * dy, -s * dx + c * dy)))
            outside = np.maximum(local - np.array(spec.size) / 2, 0.0)
            d = np.hypot(*outside.T)
        gap = min(gap, float(d.min()) - radius) if len(d) else gap
    return gap


def run_scenario(client: StackClient, scenario: Scenario, rate: float,
                 robot_radius: float) -> Result:
    client.reset(scenario.start, movers=scenario.obstacles)
    mark = client.mark()
    goal_id = client.send_goal(*scenario.goal, goal_timeout_s=float(scenario.timeout_s))
    try:
        status = client.wait_outcome(goal_id, timeout=scenario.timeout_s / rate * 3 + 30)
    except StackTimeout as error:
        print(f"  {scenario.name}: {error}", file=sys.stderr)
        client.cancel()
        return Result(scenario.name, "lost", "no outcome", None, math.nan, 0, math.nan)
    poses = client.since(mark, "poses")
    route = client.trace(goal_id).gradient
    figures = None
    if route is not None and route.status == "ok":
        figures = run_figures(np.array([p.stamp for p in poses]),
                              np.array([(p.x, p.y) for p in poses]),
                              np.array([p.v for p in poses]), [p.controller for p in poses],
                              route.route_array())
    nearest = min((d for _, d in client.since(mark, "clearances")), default=math.inf)
    xy = np.array([(p.x, p.y) for p in poses])
    stamps = np.array([p.stamp for p in poses])
    return Result(scenario.name, status.phase, status.reason, figures, nearest - robot_radius,
                  len(client.since(mark, "collisions")),
                  overshoot(xy, scenario.goal, scenario.success_radius),
                  wall_clearance(scenario, xy, robot_radius),
                  mover_gap(scenario, stamps, xy, robot_radius))


def run_local(runtime: LocalRuntime, scenario: Scenario, robot_radius: float) -> Result:
    """:func:`run_scenario` in the in-process loop."""
    run = navigate(runtime, scenario.map_path, scenario.start, scenario.goal,
                   scenario.timeout_s, scenario.obstacles)
    route = run.trace.gradient if run.trace is not None else None
    figures = None
    if route is not None and route.status == "ok":
        figures = run_figures(np.array([p.stamp for p in run.poses]), run.xy,
                              np.array([p.v for p in run.poses]), run.owners,
                              route.route_array())
    stamps = np.array([p.stamp for p in run.poses])
    return Result(scenario.name, run.status.phase, run.status.reason, figures,
                  run.min_clearance(), len(run.collisions),
                  overshoot(run.xy, scenario.goal, scenario.success_radius),
                  wall_clearance(scenario, run.xy, robot_radius),
                  mover_gap(scenario, stamps, run.xy, robot_radius))


class Local:
    """The in-process loop, with the Stack interface of :func:`main`."""

    def __init__(self, overrides: list[str], delay: float) -> None:
        self.logs = Path(tempfile.mkdtemp(prefix="jde-bench-local-"))
        self.runtime = LocalRuntime.registered(
            overrides={"follow-gradient": overrides, "vff": overrides}, traces=self.logs / "traces",
            command_delay_s=delay)

    def run(self, scenario: Scenario, robot_radius: float) -> Result:
        return run_local(self.runtime, scenario, robot_radius)

    def close(self) -> None:
        pass


class Stack:
    """One router + stack for a set of runs."""

    def __init__(self, rate: float, overrides: list[str]) -> None:
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        self.router = zenoh.open(make_config(ZenohSettings(router=self.endpoint),
                                             host_router=True))
        self.logs = Path(tempfile.mkdtemp(prefix="jde-bench-"))
        self.processes = Processes(self.endpoint, ROBOT, self.logs)
        self.session = zenoh.open(make_config(ZenohSettings(router=self.endpoint)))
        self.client = StackClient(self.session, ROBOT)
        start_stack(self.processes, "office", rate=rate, trace_dir=str(self.logs / "traces"),
                    schema_params={"follow-gradient": overrides, "vff": overrides})
        self.client.wait_ready()
        self.rate = rate

    def run(self, scenario: Scenario, robot_radius: float) -> Result:
        return run_scenario(self.client, scenario, self.rate, robot_radius)

    def close(self) -> None:
        self.client.close()
        self.session.close()
        self.processes.stop_all()
        self.router.close()


def print_results(results: list[Result]) -> None:
    print(f"{'scenario':24} {'outcome':18} {'time s':>7} {'path/route':>10} {'mean m/s':>8} "
          f"{'peak m/s':>8} {'min clear m':>11} {'wall m':>6} {'mover m':>7} {'VFF %':>6} "
          f"{'hits':>4}")
    for r in results:
        f = r.figures
        cells = ("-",) * 5 if f is None else (
            f"{f.time_s:7.1f}", f"{f.path_ratio:10.2f}", f"{f.mean_speed:8.2f}",
            f"{f.peak_speed:8.2f}", f"{100 * f.vff_share:6.1f}")
        outcome = r.phase + (f" ({r.reason})" if r.reason else "")
        mover = "-" if not math.isfinite(r.mover_gap) else f"{r.mover_gap:7.2f}"
        print(f"{r.scenario:24} {outcome:18} {cells[0]:>7} {cells[1]:>10} {cells[2]:>8} "
              f"{cells[3]:>8} {r.clearance:11.2f} {r.wall_clearance:6.2f} {mover:>7} "
              f"{cells[4]:>6} {r.collisions:4d}")
    ok = [r for r in results if r.phase == "arrived" and r.collisions == 0]
    print(f"success rate (arrived, no collision): {len(ok)}/{len(results)}")
    driven = [r.figures for r in ok if r.figures is not None and r.figures.time_s > 0]
    if driven:
        print(f"mean speed over successful runs {np.mean([f.mean_speed for f in driven]):.2f} "
              f"m/s, peak {max(f.peak_speed for f in driven):.2f} m/s")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="behaviour_bench", description=__doc__.split("\n")[0])
    parser.add_argument("--rate", type=float, default=5.0, help="sim rate (default 5)")
    parser.add_argument("--scenarios", type=Path, default=DEFAULT_SCENARIOS,
                        help="scenario file (simulator.scenario format)")
    parser.add_argument("--only", nargs="+", metavar="NAME", help="run only these scenarios")
    parser.add_argument("--no-ablation", action="store_true", help="skip Figs. 7-9")
    parser.add_argument("--local", action="store_true",
                        help="run in the in-process loop (no Zenoh, deterministic, fast); "
                             "the ablation then covers every chosen scenario")
    parser.add_argument("--delay", type=float, default=0.0,
                        help="with --local: motor command delay in sim s (default 0)")
    args = parser.parse_args(argv)
    if args.delay < 0:
        print("behaviour_bench: --delay must be >= 0", file=sys.stderr)
        return 2
    try:
        scenarios = load_scenarios(args.scenarios)
        chosen = [scenarios.get(n) for n in args.only] if args.only else scenarios.scenarios
    except ScenarioError as error:
        print(f"behaviour_bench: {error}", file=sys.stderr)
        return 2
    radius = scenarios.robot_radius

    def open_stack(overrides: list[str]) -> Local | Stack:
        return Local(overrides, args.delay) if args.local else Stack(args.rate, overrides)

    stack = open_stack([])
    try:
        results = [stack.run(s, radius) for s in chosen]
    finally:
        stack.close()
    mode = (f"in-process loop, command delay {args.delay} s" if args.local
            else f"rate {args.rate}×")
    print(f"\n== behaviour, {mode} (logs and traces: {stack.logs})")
    print_results(results)
    if args.no_ablation:
        return 0
    names = ([s.name for s in chosen] if args.local else
             [n for n in ABLATION_SCENARIOS if any(s.name == n for s in scenarios.scenarios)])
    print(f"\n== Figs. 7-9 ablation on {', '.join(names)}: mean deviation from the reference "
          "route (m) / overshoot at the goal (m) / time (s)")
    for variant, overrides in VARIANTS.items():
        stack = open_stack(overrides)
        try:
            runs = [stack.run(scenarios.get(n), radius) for n in names]
        finally:
            stack.close()
        cells = []
        for r in runs:
            if r.figures is None:
                cells.append(f"{r.scenario}: {r.phase} {r.reason}")
            else:
                cells.append(f"{r.scenario}: {r.figures.mean_deviation:.3f} / "
                             f"{r.overshoot:.2f} / {r.figures.time_s:.1f}"
                             + ("" if r.phase == "arrived" else f" ({r.phase} {r.reason})")
                             + (f" hits {r.collisions}" if r.collisions else ""))
        print(f"{variant:26} " + "   ".join(cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
