"""Command-line argument types and the parser shared by the user programs (jde, jde-ctl,
jde-eval): bad input is one line on stderr and exit status 2, never a traceback."""

from __future__ import annotations

import argparse
import importlib
import math
from collections.abc import Mapping
from typing import NoReturn

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_TIMEOUT = 0, 1, 2, 3
"""Exit statuses of the user programs: done, failed (reason on stderr), bad input or no
stack, a bounded wait ran out."""


class Failure(Exception):
    """A command that could not do its job: a one-line message and its exit status."""

    def __init__(self, message: str, code: int = EXIT_FAILED) -> None:
        super().__init__(message)
        self.code = code


Commands = Mapping[str, tuple[str, str]]
"""A program's subcommands: name → (module with ``main(argv) -> int``, one-line help)."""


def commands_usage(prog: str, commands: Commands, *first: str) -> str:
    """The usage of a program of subcommands: one line each, after the ``first`` lines."""
    lines = [f"usage: {prog} COMMAND [options]  ({prog} COMMAND --help for each)", "",
             "commands:", *first]
    lines += [f"  {name:<8} {text}" for name, (_module, text) in commands.items()]
    return "\n".join(lines)


def run_command(commands: Commands, argv: list[str]) -> int | None:
    """The exit status of subcommand ``argv[0]`` run on the rest (its module imported only
    now); None when ``argv[0]`` is none of ``commands``."""
    if argv and argv[0] in commands:
        return importlib.import_module(commands[argv[0]][0]).main(argv[1:])
    return None


class OneLineParser(argparse.ArgumentParser):
    """argparse without the usage dump: ``prog: error: message`` and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def finite(text: str) -> float:
    """argparse type: a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive(text: str) -> float:
    """argparse type: a finite number > 0."""
    value = finite(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
    return value


def non_negative(text: str) -> float:
    """argparse type: a finite number >= 0 (rates, where 0 means "as fast as possible")."""
    value = finite(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number >= 0")
    return value


def _integer(text: str, what: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None


def port_number(text: str) -> int:
    """argparse type: a TCP port, 0 = any free one."""
    value = _integer(text, "a port number")
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"port {value} is not in 0..65535")
    return value


def positive_int(text: str) -> int:
    """argparse type: a whole number >= 1 (counts of workers)."""
    value = _integer(text, "a whole number")
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 1")
    return value


VIEW_PORT = 8080  # the live page's HTTP/WebSocket port (jde view, jde up --view)
FOXGLOVE_PORT = 8765  # Foxglove's own default for a WebSocket data source


def add_foxglove_arguments(parser: argparse.ArgumentParser, when: str = "") -> None:
    """``--foxglove`` and ``--foxglove-port`` (``when``: the option they need, if any), as
    ``jde view`` and ``jde up`` take them."""
    parser.add_argument("--foxglove", action="store_true",
                        help=f"{when}also serve the live data to Foxglove (foxglove-sdk "
                             "WebSocket server on --foxglove-port)")
    parser.add_argument("--foxglove-port", type=port_number, default=FOXGLOVE_PORT,
                        metavar="PORT", help="Foxglove WebSocket port (default %(default)s)")
