"""jde-eval: run a scenario file on the full multi-process stack, headless, and write one
JSON record per scenario.

The stack (runtime hosting a private router on a free loopback port unless ``--router``,
simulator, every registered schema) is started once; each scenario resets the simulator (map,
start, moving obstacles) paused at t = 0, sends the goal, lets the world go once Navigation
is awake, and follows Navigation's status and the robot's poses in sim time until arrival,
failure or the scenario's ``timeout_s``. By default the stack runs in lockstep
(:mod:`jde_runtime.core.lockstep`): as fast as the processes allow, and the records do not depend
on the machine's speed or load (``--no-lockstep --rate R``: the clock runs R× real time
whatever the schemas do). ``--workers N`` runs N private stacks side by side, ``--dask``
sends the scenarios to a Dask cluster (:mod:`evaluation.worker_pool`).

Record fields: name, reached, reason ("" when reached; Navigation's failure reason,
"timeout", "missed" = arrived outside success_radius, "stalled" = the sim clock stopped,
"simulator_restarted" = its process started again during the run, or "sim_refused"), time_s
(sim), path_length_m, collisions, min_clearance_m (smallest laser range minus the robot
radius), mean_speed (path / time), peak_speed, vff_fraction (VFF's share
of the time a schema drove), route_length_m (Build-Gradient's reference route, 0 when none),
score (BARN's: success · OT / clip(T, 2·OT, 8·OT), OT = the scenario's optimal_time_s or
the route at 2 m/s; success = reached without collision) and spl (success · route /
max(path, route)); band (the scenario's label) and collisions_standing (contacts that began
while the robot stood still). At the end a summary per band (:mod:`evaluation.records`:
success, contacts, near misses below ``robot.clearance``, time, score).

The JSON file is rewritten (atomically: a temporary file beside it, then a rename) after every
scenario, so it always holds every record finished so far, in scenario order whichever stack
finished it: an interrupted evaluation (Ctrl-C, SIGTERM) or a failed stack keeps them.

Exit status: 0 every scenario ran (whatever its outcome), 1 the stack failed, 2 bad input
(nothing is started then), 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import threading
from pathlib import Path
from typing import Any

from bringup import secure
from bringup.composition import add_stack_arguments
from evaluation import worker_pool
from evaluation.outcome import EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, ProgressBar
from evaluation.private_stack import StackPlan
from evaluation.records import format_summary, summarize
from evaluation.stack_evaluation import GOAL_MARGIN_S
from jde_runtime.config import params as parameters
from jde_runtime.config.robot_body import ROBOT_NODE, RobotSpec
from jde_runtime.plumbing.files import write_text_atomic
from jde_runtime.plumbing.process import setup_logging, stop_on_signals
from jde_runtime.security import acl
from jde_runtime.transport.zenoh_session import ZenohSettings, check_endpoint
from jde_runtime.wire.keys import Keys
from operator_tools.command_line import OneLineParser, non_negative, positive_int
from schemas.body import body_footprint
from simulator.scenario import Scenario, ScenarioError, ScenarioSet, load_scenarios

REALTIME_RATE = 10.0  # sim s per wall s without lockstep, unless --rate


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="jde-eval",
        description="Run every scenario of SCENARIOS.yaml on the full multi-process stack "
                    "(headless) and write a JSON list, one record per scenario: name, "
                    "reached, reason, time_s, path_length_m, collisions, min_clearance_m, "
                    "mean_speed, peak_speed, vff_fraction, route_length_m, score (BARN's "
                    "formula) and spl. Times are sim seconds.",
        epilog="The JSON is rewritten (atomically) after every scenario: an interrupted run "
               "keeps its finished records. Exit status: 0 every scenario ran, 1 the stack "
               "failed, 2 bad input, 130 interrupted. Scenario file format: see "
               "simulator/scenario.py and scenarios/README.md")
    parser.add_argument("scenarios", metavar="SCENARIOS.yaml", help="scenario file")
    parser.add_argument("--json", required=True, metavar="OUT.json", help="results file")
    parser.add_argument("--lockstep", action=argparse.BooleanOptionalAction, default=True,
                        help="lockstep (default): the world steps past an instant only once "
                             "every schema due there has iterated, as fast as the processes "
                             "allow; the records do not depend on the machine's speed. "
                             "--no-lockstep: the clock runs at --rate whatever the schemas do")
    parser.add_argument("--rate", type=non_negative, default=None,
                        help="sim seconds per wall second (0 = as fast as possible; default "
                             f"0 in lockstep, where it is a cap, else {REALTIME_RATE:g})")
    parser.add_argument("--workers", type=positive_int, default=1, metavar="N",
                        help="run N private stacks side by side (one router each), the "
                             "scenarios shared among them (default %(default)s)")
    parser.add_argument("--dask", metavar="ADDRESS",
                        help="send the scenarios to the Dask scheduler at ADDRESS (each worker "
                             "runs its own stack), or 'local' for a LocalCluster of --workers "
                             "processes; needs the 'dask' extra (pip install 'jde-nav[dask]')")
    parser.add_argument("--png-dir", metavar="DIR", type=Path,
                        help="also draw Fig. 5 of each run to DIR/NAME.png")
    parser.add_argument("--record-dir", metavar="DIR", type=Path,
                        help="also record each scenario's run to DIR/NAME.mcap (jde record)")
    parser.add_argument("--only", action="append", metavar="NAME", default=[],
                        help="run only this scenario (repeatable)")
    parser.add_argument("--router", default=None, metavar="ENDPOINT",
                        help="router endpoint for the private stack (default: a free "
                             "loopback port)")
    parser.add_argument("--robot", default="eval", help="robot name (default %(default)s)")
    parser.add_argument("--log-dir", metavar="DIR", type=Path,
                        help="keep every process's output in DIR/NAME.log (default: a "
                             "temporary directory, shown when something fails)")
    add_stack_arguments(parser)
    return parser


def _select(scenarios: ScenarioSet, only: list[str]) -> list[Scenario]:
    if not only:
        return list(scenarios.scenarios)
    return [scenarios.get(name) for name in only]


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        scenario_set = load_scenarios(args.scenarios)
        selected = _select(scenario_set, args.only)
        router = check_endpoint(args.router) if args.router else None
        if router and (args.workers > 1 or args.dask):
            raise ValueError("--router names one stack's router: not with --workers > 1 "
                             "or --dask")
        if args.dask and args.record_dir:
            raise ValueError("--record-dir records on this machine: not with --dask")
        Keys(args.robot)
        if args.params:
            parameters.load_all(args.params)
        if args.dask:
            worker_pool.check_dask()
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        for directory in (args.png_dir, args.record_dir):
            if directory is not None:
                directory.mkdir(parents=True, exist_ok=True)
        # A bad secrets directory is bad input: each stack uses it as its own (worker_pool).
        secure.as_role(ZenohSettings(robot=args.robot), args.secrets, acl.SIM_CONTROL_ROLE)
    except (ScenarioError, ValueError, parameters.ParameterError) as error:
        print(f"jde-eval: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as error:
        print(f"jde-eval: error: {error.filename}: {error.strerror}", file=sys.stderr)
        return EXIT_USAGE
    setup_logging("jde.eval", args.verbose)
    if not args.verbose:  # stderr belongs to the progress bar
        logging.getLogger("jde").setLevel(logging.WARNING)
    stop = stop_on_signals()
    body = {**parameters.node_params(ROBOT_NODE, args.params), **scenario_set.robot}
    footprint = body_footprint(RobotSpec.from_section(body))
    plan = StackPlan(
        robot=args.robot, lockstep=args.lockstep,
        rate=args.rate if args.rate is not None else (0.0 if args.lockstep else REALTIME_RATE),
        params=args.params, verbose=args.verbose, footprint=footprint, body=scenario_set.robot,
        goal_timeout_s=max(s.timeout_s for s in selected) + GOAL_MARGIN_S, router=router,
        secrets=args.secrets,
        maps=tuple(dict.fromkeys(str(Path(path).parent) for s in selected
                                 for path in (s.map_path, s.known_map_path) if path)))
    results = Results(args.json, selected)
    bar = ProgressBar(len(selected), live=args.workers == 1 and not args.dask)
    try:
        if args.dask:
            code = worker_pool.run_dask(args.dask, plan, selected, args.workers, results.add,
                                      bar, args.png_dir)
        else:
            code = worker_pool.run_workers(plan, selected, args.workers, results.add, bar, stop,
                                         args.png_dir, args.log_dir, args.record_dir)
    finally:
        records = results.ordered()
        _write(args.json, records)  # also when something unexpected raised
    if code == EXIT_OK:
        reached = sum(1 for r in records if r["reached"])
        print(f"jde-eval: {reached}/{len(records)} scenarios reached; wrote {args.json}\n"
              + format_summary(summarize(records, body["clearance"]), body["clearance"]),
              file=sys.stderr)
    elif code == EXIT_INTERRUPTED or stop.is_set():
        print(f"\njde-eval: interrupted during scenario {len(records) + 1}/{len(selected)}; "
              f"kept {len(records)} finished record(s) in {args.json}", file=sys.stderr)
        code = EXIT_INTERRUPTED
    else:
        print(f"jde-eval: kept {len(records)} finished record(s) in {args.json}",
              file=sys.stderr)
    return code


class Results:
    """The records as they arrive (from any thread), written in scenario order each time."""

    def __init__(self, path: str, scenarios: list[Scenario]) -> None:
        self.path = path
        self.count = len(scenarios)
        self._lock = threading.Lock()
        self._records: dict[int, dict[str, Any]] = {}

    def add(self, index: int, record: dict[str, Any]) -> None:
        with self._lock:
            self._records[index] = record
            _write(self.path, self.ordered())

    def ordered(self) -> list[dict[str, Any]]:
        return [self._records[index] for index in sorted(self._records)]


def _write(path: str, records: list[dict[str, Any]]) -> None:
    write_text_atomic(path, json.dumps(records, indent=2) + "\n")


if __name__ == "__main__":
    sys.exit(main())
