"""jde-plan: run the gradient planner alone on a map and save the fields and the route.

Exit status: 0 planned, 1 no route (unreachable goal, goal/start in an obstacle or outside
the map), 2 bad arguments, map or parameter file, or an output that cannot be written.
Errors are one line on stderr.
"""

from __future__ import annotations

import argparse
import sys
from typing import NoReturn

import numpy as np

from jde_runtime.config.params import (
    ParameterError,
    add_params_arguments,
    apply_overrides,
    node_params,
)
from maps import MapError, load_map
from navigation.figure import render_run_png
from navigation.gradient import GradientParams, PlanningError, plan_gradient, warm_up
from schemas.body import planner_params

NODE = "build-gradient"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="jde-plan",
        description="Build the gradient distance field of MAP towards --to and the reference "
                    "route from --from, save them to an .npz (target m with inf where "
                    "unreachable, obstacle, field, route N×2 world m, resolution, origin) and "
                    "print the route length and the planning time. Unknown map cells count as "
                    "occupied. Exit 1 when there is no route, 2 on bad input.",
        epilog="Planner parameters come from the build-gradient section of the parameter file.")
    parser.add_argument("map", metavar="MAP", help="map_server YAML path or shipped map name")
    parser.add_argument("--from", dest="start", nargs=2, type=float, required=True,
                        metavar=("X", "Y"), help="start (robot) position, world m")
    parser.add_argument("--to", dest="goal", nargs=2, type=float, required=True,
                        metavar=("X", "Y"), help="destination, world m")
    parser.add_argument("--out", required=True, metavar="FILE.npz", help="output arrays")
    parser.add_argument("--png", metavar="FILE.png", help="also draw field and route (Fig. 5)")
    parser.add_argument("--robot-radius", type=float, metavar="R",
                        help="inflation radius in m: cells closer than R to an obstacle are "
                             "impassable (0 = point robot; default robot.radius + "
                             "inflation_margin of the parameters)")
    add_params_arguments(parser)
    return parser


def _fail(message: str, status: int) -> NoReturn:
    sys.stderr.write(f"jde-plan: error: {message}\n")
    raise SystemExit(status)


def main(argv: list[str] | None = None) -> None:
    args = _parser().parse_args(argv)
    try:
        values = apply_overrides(node_params(NODE, args.params), args.param, node=NODE)
        if args.robot_radius is not None:
            params = GradientParams.from_params({**values, "robot_radius": args.robot_radius})
        else:
            params = planner_params(values)
        grid = load_map(args.map)
    except (ParameterError, MapError, ValueError) as error:
        _fail(str(error), 2)
    compile_s = warm_up()
    try:
        plan = plan_gradient(grid.solid, grid.resolution, grid.origin[:2],
                             tuple(args.start), tuple(args.goal), params)
    except PlanningError as error:
        _fail(f"{error.reason}: {error}", 1)
    try:
        with open(args.out, "wb") as out:
            np.savez_compressed(out, target=plan.target, obstacle=plan.obstacle,
                                field=plan.field, route=plan.route,
                                resolution=np.float64(plan.resolution),
                                origin=np.array(plan.origin, np.float64))
        if args.png:
            render_run_png(args.png, plan.field, plan.resolution, plan.origin, plan.route,
                           goal=plan.goal, blocked=plan.impassable)
    except (OSError, ValueError) as error:
        _fail(f"cannot write output: {error}", 2)
    print(f"route length {plan.route_length_m:.3f} m, {len(plan.route)} points; "
          f"planning took {plan.elapsed_s * 1000:.1f} ms "
          f"(kernel compile/cache load {compile_s * 1000:.0f} ms, not included)")


if __name__ == "__main__":
    main()
