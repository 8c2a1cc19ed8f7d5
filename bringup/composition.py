"""The stack ``jde up`` and ``jde-eval`` start, as the supervisor's process specs: the runtime,
the simulator (or a ROS 2 robot bridge) and the registered schemas, each with its arguments;
and what the supervisor's zygote preloads for them."""

from __future__ import annotations

import argparse
import importlib
import os
from dataclasses import dataclass, field, replace

from jde_runtime.config.params import load_all
from jde_runtime.config.plugins import registered_schemas
from jde_runtime.config.robot_body import overrides as robot_overrides
from jde_runtime.security.vouching import EXIT_REFUSED
from simulator.scenario import read_robot
from supervisor.supervision import ProcessSpec

PRELOAD = "bringup.composition:preload"
"""The zygote's call for the stack (see :mod:`supervisor.zygote`)."""


def preload() -> None:
    """In the zygote, before it forks: import the registered schemas' modules (the schema
    processes load them by name) and parse the shipped parameter files once."""
    for target in registered_schemas().values():
        importlib.import_module(target.partition(":")[0])
    load_all()


SCHEMAS = tuple(registered_schemas())
"""The stack's schema processes: every registered schema, in start order."""


@dataclass(frozen=True)
class StackOptions:
    """What ``jde up`` and ``jde-eval`` start; None / False = the child's default."""

    router: str
    robot: str
    external_router: bool = False
    map: str | None = None
    rate: float | None = None
    scenario: str | None = None
    scenario_name: str | None = None
    params: str | None = None
    sim: bool = True
    schemas: tuple[str, ...] = SCHEMAS
    verbose: bool = False
    schema_params: dict[str, list[str]] = field(default_factory=dict)  # name → key=value
    lockstep: bool = False  # runtime and simulator in lockstep (the schemas follow the runtime)
    ros2_robot: bool = False  # a ROS 2 robot (jde ros2 robot) in place of the simulator
    maps: tuple[str, ...] = ()  # more directories the simulator may open maps from (--maps)
    body: dict[str, float] = field(default_factory=dict)
    """The robot for every process (a ``robot:`` section: radius, speeds, accelerations);
    empty: the ``robot:`` of ``scenario`` when given, else the parameters' own."""


def add_stack_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of a program that starts whole stacks (``jde up``, ``jde-eval``), passed on
    to every process of them: --params, --secrets (every process under its role; the program
    itself as the evaluator, the role that may reset the simulator) and -v."""
    parser.add_argument("--params", metavar="FILE", default=os.environ.get("JDE_PARAMS"),
                        help="parameter YAML keyed by node, for every process (env JDE_PARAMS)")
    parser.add_argument("--secrets", metavar="DIR", default=os.environ.get("JDE_SECRETS"),
                        help="secure mode: run every process under its own role with the "
                             "credentials `jde secrets DIR` made, the router with their users "
                             "and the role ACL, and this program as the evaluator (the role "
                             "that may reset the simulator; env JDE_SECRETS)")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging everywhere")


def robot_section(options: StackOptions) -> dict[str, float]:
    """The robot the stack is started with: ``options.body``, else the scenario file's
    ``robot:`` section (a scenario's robot is the whole stack's, not only the simulator's)."""
    if options.body:
        return dict(options.body)
    return read_robot(options.scenario) if options.scenario else {}


def stack_specs(options: StackOptions) -> list[ProcessSpec]:
    """The processes of the stack, in start order: runtime, simulator (or the ROS 2 robot
    bridge), schemas."""
    common = ("--router", options.router, "--robot", options.robot)
    params = ("--params", options.params) if options.params else ()
    body = tuple(arg for value in robot_overrides(robot_section(options))
                 for arg in ("--param", value))
    verbose = ("-v",) if options.verbose else ()
    lockstep = ("--lockstep",) if options.lockstep else ()
    runtime = common + params + verbose + lockstep + (("--external-router",)
                                                      if options.external_router else ())
    specs = [ProcessSpec("runtime", "jde_runtime.transport.runtime_service", runtime)]
    if options.sim:
        sim = list(common + params + verbose + lockstep)
        if options.map:
            sim += ["--map", options.map]
        if options.rate is not None:
            sim += ["--rate", repr(float(options.rate))]
        if options.scenario:
            sim += ["--scenario", options.scenario]
        if options.scenario_name:
            sim += ["--scenario-name", options.scenario_name]
        sim += [arg for directory in options.maps for arg in ("--maps", directory)]
        sim += body
        specs.append(ProcessSpec("sim", "simulator.sim_service", tuple(sim)))
    elif options.ros2_robot:  # the bridge plays the simulator's part: same keys, same map query
        bridge = common + params + verbose + (("--map", options.map) if options.map else ())
        specs.append(ProcessSpec("ros2", "ros2_bridge.robot", bridge + body))
    for name in options.schemas:
        overrides = tuple(arg for value in options.schema_params.get(name, [])
                          for arg in ("--param", value))
        if options.ros2_robot and name == "vff":  # a ROS laser's scans fall off VFF's grid
            overrides = ("--param", "iterate_on_scan=true") + overrides
        specs.append(ProcessSpec(name, "jde_runtime.transport.schema_cli",
                                 (name, "--clock", "sim") + common + params + verbose + body
                                 + overrides))
    # The runtime refuses a process under a name another one holds: never a reason to give up.
    return [replace(spec, refused_code=EXIT_REFUSED) for spec in specs]
