"""Run one JDE schema as its own process (jde-schema: the normal way, and for debugging). It
announces itself to the runtime over Zenoh, stays SLEPT until its parent (or jde-ctl) wakes it,
and iterates every `period` seconds of sim time while awake."""

from __future__ import annotations

import argparse
import sys

from jde_runtime.config import params as parameters
from jde_runtime.config.plugins import registered_schemas
from jde_runtime.config.registry import resolve
from jde_runtime.core.schema_clock import ClockMode
from jde_runtime.plumbing.process import setup_logging, startup_errors, stop_on_signals, yield_cpu
from jde_runtime.security.vouching import EXIT_REFUSED
from jde_runtime.transport.host import SchemaHost
from jde_runtime.transport.zenoh_session import (
    add_zenoh_arguments,
    open_session,
    settings_from_args,
)
from jde_runtime.wire.keys import Keys, check_name


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jde-schema", description=__doc__,
        epilog=f"Exit status {EXIT_REFUSED}: the runtime refused it (another live process owns "
               f"NAME). Registered schemas: {', '.join(registered_schemas())}")
    parser.add_argument("name", help="schema name (a registered one, or any name with --class)")
    parser.add_argument("--class", dest="schema_class", metavar="MODULE:CLASS",
                        help="schema class to run under NAME (default: the registered one)")
    parameters.add_params_arguments(parser)
    parser.add_argument("--clock", choices=[mode.value for mode in ClockMode],
                        default=ClockMode.AUTO.value,
                        help="time base: sim (simulator clock only), wall, or auto (wall until "
                             "a simulator clock is heard; default)")
    add_zenoh_arguments(parser)
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    log = setup_logging(f"jde.{args.name}", args.verbose)
    stop = stop_on_signals()
    with startup_errors("jde-schema"):
        name = check_name(args.name, "schema name")
        schema_type = resolve(args.schema_class or name)
        node = schema_type.node or name
        values = parameters.apply_overrides(parameters.node_params(node, args.params),
                                            args.param, strict=bool(schema_type.node),
                                            node=node)
        settings = settings_from_args(args)
        keys = Keys(settings.robot, settings.user)  # (its role: its own lane of the tree)
        yield_cpu(int(values.get("nice", 0)))
        session = open_session(settings, stop=stop)
    with session:
        host = SchemaHost(session, keys, schema_type, name, values, ClockMode(args.clock), stop)
        host.run()
    if host.refused is not None:
        print(f"jde-schema: {name}: refused by the runtime: {host.refused}", file=sys.stderr)
        return EXIT_REFUSED
    log.info("stopped")
    return 0


if __name__ == "__main__":
    sys.exit(main())
