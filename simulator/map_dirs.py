"""Which directories a simulator answering the network may open maps from.

A reset request names its map, and anyone with the right to reset (the evaluator role) could
otherwise make the simulator open and parse any file of the host, the error reply telling
whether it exists and parses. So ``jde-sim`` opens only: the shipped maps, the directory of
its ``--map``, of its ``--scenario`` file and of every map that file names, and each
``--maps DIR`` (the command line is the machine owner's word; the network's is not).
"""

from __future__ import annotations

import argparse
import contextlib
from pathlib import Path

from maps import MAPS_DIR, MapError, resolve_map_path
from simulator.scenario import load_scenarios


def add_maps_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--maps", metavar="DIR", action="append", default=[],
                        help="also open maps a reset names from DIR (repeatable; always: the "
                             "shipped maps, the directories of --map and of --scenario)")


def allowed_map_dirs(args: argparse.Namespace) -> tuple[Path, ...]:
    """The directories of ``args`` (``--map``, ``--scenario``, ``--maps``) maps may come from."""
    dirs = [MAPS_DIR, *(Path(d).resolve() for d in args.maps)]
    if args.map:
        with contextlib.suppress(MapError):  # the initial reset says what is wrong with it
            dirs.append(resolve_map_path(args.map).parent)
    if args.scenario:
        dirs.append(Path(args.scenario).resolve().parent)
        dirs += [Path(path).parent for s in load_scenarios(args.scenario).scenarios
                 for path in (s.map_path, s.known_map_path) if path]
    return tuple(dict.fromkeys(dirs))
