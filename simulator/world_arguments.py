"""The command-line arguments that choose the simulated world, shared by ``jde-sim`` and
``jde up`` (which passes them on to its simulator)."""

from __future__ import annotations

import argparse
import math


def sim_rate(text: str) -> float:
    """argparse type: a sim rate, a finite number ≥ 0 (0 = as fast as possible)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a rate ≥ 0")
    return value


def add_world_arguments(parser: argparse.ArgumentParser,
                        rate_default: float | None = 1.0) -> None:
    """--map, --rate, --scenario and --scenario-name (``rate_default`` None: the caller
    decides when --rate is not given)."""
    parser.add_argument("--map", metavar="NAME|PATH",
                        help="shipped map name (office, small) or map_server YAML "
                             "(default: office, or the scenario's map)")
    parser.add_argument("--rate", type=sim_rate, default=rate_default,
                        help="sim seconds per wall second: 1 real time, 10 ten times faster, "
                             "0 as fast as possible (default "
                             + ("1, or 0 with --lockstep" if rate_default is None
                                else "%(default)s") + ")")
    parser.add_argument("--scenario", metavar="FILE",
                        help="scenario file: the world (map, start pose, moving obstacles) of "
                             "one of its scenarios")
    parser.add_argument("--scenario-name", metavar="NAME",
                        help="scenario of --scenario to load (default: the first)")
