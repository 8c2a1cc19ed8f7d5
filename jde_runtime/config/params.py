"""Parameters of every node, from YAML keyed by node name, with CLI overrides, and the one
rule every change of a parameter obeys (``--param``, a file, a modulation): its type and its
declared range.

The defaults: the runtime's ``jde_runtime/config/params.yaml`` plus the file each plugin ships (see
:mod:`jde_runtime.config.plugins`), units in their comments. ``--params FILE`` (one YAML keyed by
node)
overrides any of them value by value; ``--param key=value`` one value of the node being started.

Each shipped file ends with a ``ranges:`` section, keyed by node like the parameters (``"*"``:
every node), that declares the allowed values of the numeric parameters with their unit::

    ranges:
      follow-gradient:
        period: 0.01..10 s         # LOW..HIGH UNIT, both ends included
        vicinity: 3|5 cells        # one of these values
        friction: 0..10            # no unit: dimensionless

A value outside its range is refused like a value of the wrong type: ``--param`` and a file
with a one-line :class:`ParameterError`, a modulation with one warning (and ignored).
"""

from __future__ import annotations

import argparse
import copy
import functools
import logging
import math
import os
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from jde_runtime.config.plugins import parameter_files
from jde_runtime.config.robot_body import ROBOT_NODE, prefixed

DEFAULTS_FILE = "params.yaml"
RANGES = "ranges"  # the section of a shipped file that declares the allowed values
EVERY_NODE = "*"  # a ranges entry for every node (e.g. every schema's period)
MAX_REPORTED = 256  # distinct refused modulations logged per schema; later ones at debug


class ParameterError(ValueError):
    """A parameter file or override that cannot be used."""


_NUMBER = r"[-+]?(?:\d+(?:\.\d+)?|\.\d+)(?:[eE][-+]?\d+)?"
_INTERVAL = re.compile(rf"^\s*({_NUMBER})\s*\.\.\s*({_NUMBER})\s*(.*?)\s*$")
_CHOICES = re.compile(rf"^\s*({_NUMBER}(?:\s*\|\s*{_NUMBER})+)\s*(.*?)\s*$")


@dataclass(frozen=True)
class Range:
    """The allowed values of one numeric parameter: ``low``..``high`` (both included) or one
    of ``choices``, in ``unit`` ("" = dimensionless)."""

    low: float = -math.inf
    high: float = math.inf
    choices: tuple[float, ...] = ()
    unit: str = ""

    @classmethod
    def parse(cls, text: Any, where: str) -> Range:
        """``"LOW..HIGH UNIT"`` or ``"A|B|... UNIT"``; ParameterError otherwise."""
        if isinstance(text, str):
            interval = _INTERVAL.match(text)
            if interval and ".." not in interval[3]:
                low, high = float(interval[1]), float(interval[2])
                if low <= high:
                    return cls(low=low, high=high, unit=interval[3])
            choices = _CHOICES.match(text)
            if choices:
                values = tuple(float(v) for v in choices[1].split("|"))
                return cls(choices=values, unit=choices[2])
        raise ParameterError(f"{where}: expected 'LOW..HIGH UNIT' or 'A|B UNIT', got {text!r}")

    def __str__(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        if self.choices:
            return f"one of {', '.join(map(_number, self.choices))}{unit}"
        return f"[{_number(self.low)}, {_number(self.high)}]{unit}"

    def check(self, key: str, value: Any) -> None:
        """ParameterError unless ``value`` is an allowed number (or None: "not set")."""
        if value is None:
            return
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"parameter {key!r} expects a number in {self}, got {value!r}")
        allowed = (value in self.choices if self.choices
                   else self.low <= value <= self.high)
        if not allowed:
            raise ParameterError(f"parameter {key!r} = {value!r} is outside its range {self}")


Ranges = Mapping[str, Range]


def _number(value: float) -> str:
    """A bound as written in the file: 9007199254740992 rather than 9.0072e+15."""
    return str(int(value)) if value.is_integer() and abs(value) < 1e17 else f"{value:g}"


def load_all(path: str | os.PathLike[str] | None = None) -> dict[str, dict[str, Any]]:
    """Every node's parameters: the shipped defaults, overridden value by value by the YAML
    file at ``path`` when given (each of its values obeys :func:`coerce` and the ranges)."""
    data = copy.deepcopy(_shipped()[0])
    if path is not None:
        try:
            text = Path(path).read_text()
        except OSError as error:
            raise ParameterError(f"cannot read parameter file {path}: {error.strerror}") from None
        parsed = _parse(text, str(path))
        if RANGES in parsed:
            raise ParameterError(f"{path}: '{RANGES}' is declared by the shipped parameter "
                                 "files only")
        for node, values in parsed.items():
            defaults = data.setdefault(node, {})
            ranges = node_ranges(node)
            for key, value in values.items():
                if key in defaults or key in ranges:
                    try:
                        value = coerce(key, value, defaults.get(key), ranges.get(key))
                    except ParameterError as error:
                        raise ParameterError(f"{path}: {node}: {error}") from None
                defaults[key] = value
    return data


def node_ranges(node: str) -> dict[str, Range]:
    """The declared ranges of ``node``'s parameters (those for every node included)."""
    ranges = _shipped()[1]
    return {**ranges.get(EVERY_NODE, {}), **ranges.get(node, {})}


@functools.cache
def _shipped() -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, Range]]]:
    """The shipped defaults and ranges, checked against each other once per process."""
    data: dict[str, dict[str, Any]] = {}
    ranges: dict[str, dict[str, Range]] = {}
    for source in [resources.files(__package__).joinpath(DEFAULTS_FILE), *parameter_files()]:
        parsed = _parse(source.read_text(), str(source))
        for node, entries in parsed.pop(RANGES, {}).items():
            if not isinstance(entries, dict):
                raise ParameterError(f"{source}: {RANGES}.{node}: expected a map")
            for key, text in entries.items():
                where = f"{source}: {RANGES}.{node}.{key}"
                ranges.setdefault(str(node), {})[str(key)] = Range.parse(text, where)
        for node, values in parsed.items():
            data.setdefault(node, {}).update(values)
    for node, entries in ranges.items():
        if node == EVERY_NODE:
            continue
        for key in entries:
            if key not in data.get(node, {}):
                raise ParameterError(f"{RANGES}.{node}.{key}: no such parameter")
    for node, values in data.items():
        allowed = {**ranges.get(EVERY_NODE, {}), **ranges.get(node, {})}
        for key, value in values.items():
            if key in allowed:
                try:
                    allowed[key].check(key, value)
                except ParameterError as error:
                    raise ParameterError(f"shipped default of {node}: {error}") from None
    return data, ranges


def _parse(text: str, source: str) -> dict[str, dict[str, Any]]:
    try:
        data = yaml.safe_load(text) or {}
    except yaml.YAMLError as error:
        raise ParameterError(f"{source}: not valid YAML ({error})") from None
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ParameterError(f"{source}: expected a map of node name → map of parameters")
    return data


def node_params(node: str, path: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """The parameters of ``node`` (an empty map when the file has no section for it), plus
    the robot's description as ``robot.<key>`` entries (:mod:`jde_runtime.config.robot_body`): every
    node derives its size-dependent values from that one section."""
    data = load_all(path)
    params = dict(data.get(node, {}))
    if node != ROBOT_NODE:
        params.update(prefixed(data.get(ROBOT_NODE, {})))
    return params


def parse_override(text: str) -> tuple[str, Any]:
    """``key=value`` → (key, value), the value read as YAML (numbers, booleans, lists)."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise ParameterError(f"bad --param {text!r}: expected key=value")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError:
        value = raw
    return key.strip(), value


def apply_overrides(params: dict[str, Any], overrides: list[str],
                    *, strict: bool = True, node: str = "") -> dict[str, Any]:
    """Return ``params`` updated with ``key=value`` overrides; unknown keys are an error
    when ``strict`` (a typo must not silently keep the default), and a value must keep the
    type of the default and lie in ``node``'s declared range (see :func:`coerce`)."""
    result = dict(params)
    ranges = node_ranges(node)
    for text in overrides:
        key, value = parse_override(text)
        if key in result:
            value = coerce(key, value, result[key], ranges.get(key))
        elif key in ranges:  # e.g. a period the schema class defaults in code
            value = coerce(key, value, None, ranges[key])
        elif strict:
            known = ", ".join(sorted(result)) or "none"
            raise ParameterError(f"unknown parameter {key!r} (known: {known})")
        result[key] = value
    return result


def coerce(key: str, value: Any, default: Any, allowed: Range | None = None) -> Any:
    """``value`` as a new value of the parameter ``key`` whose default is ``default``, or
    ParameterError. The one rule: a bool takes a bool; a number takes a finite number (a
    float parameter stays a float; an int one takes integral values only); a string takes any
    scalar, as text; a list takes a list; a parameter without a default takes anything; and a
    number must lie in the parameter's range ``allowed`` when it has one."""
    if isinstance(value, float) and not math.isfinite(value):
        raise ParameterError(f"parameter {key!r} must be a finite number, got {value!r}")
    result = _typed(key, value, default)
    if allowed is not None:
        allowed.check(key, result)
    return result


def _typed(key: str, value: Any, default: Any) -> Any:
    if isinstance(default, bool):
        if isinstance(value, bool):
            return value
    elif isinstance(default, (int, float)):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if isinstance(default, float):
                return float(value)
            if float(value).is_integer():
                return int(value)
    elif isinstance(default, str):
        if isinstance(value, (str, int, float)) and not isinstance(value, bool):
            return str(value)
    elif isinstance(default, list):
        if isinstance(value, list):
            return value
    elif default is None:
        return value
    raise ParameterError(f"parameter {key!r} expects a {type(default).__name__}, got {value!r}")


def merge_params(params: dict[str, Any], updates: dict[str, Any], log: logging.Logger,
                 ranges: Ranges | None = None,
                 reported: set[tuple[str, str]] | None = None) -> dict[str, Any]:
    """Apply modulation ``updates`` to ``params`` in place and return what changed: unknown
    keys and values that :func:`coerce` refuses (type or range) are ignored and logged — once
    per distinct (key, value) when a ``reported`` set is kept, so a parent repeating a bad
    modulation every period does not flood the log."""
    ranges = ranges or {}
    changed = {}
    for key, value in updates.items():
        if key not in params:
            _refused(log, reported, key, value, "unknown parameter")
            continue
        try:
            value = coerce(key, value, params[key], ranges.get(key))
        except ParameterError as error:
            _refused(log, reported, key, value, str(error))
            continue
        if value != params[key]:
            changed[key] = value
    params.update(changed)
    if changed:
        log.info("modulated: %s", changed)
    return changed


def modulation_merger(node: str) -> Callable[[dict[str, Any], dict[str, Any], logging.Logger,
                                              set[tuple[str, str]]], dict[str, Any]]:
    """:func:`merge_params` with ``node``'s ranges: what a schema's lifecycle applies its
    modulations with (:data:`jde_runtime.core.lifecycle.ParamsMerger`)."""
    ranges = node_ranges(node)

    def merge(params: dict[str, Any], updates: dict[str, Any], log: logging.Logger,
              reported: set[tuple[str, str]]) -> dict[str, Any]:
        return merge_params(params, updates, log, ranges, reported)
    return merge


def _refused(log: logging.Logger, reported: set[tuple[str, str]] | None, key: str,
             value: Any, why: str) -> None:
    mark = (key, repr(value)[:100])
    first = reported is None or (mark not in reported and len(reported) < MAX_REPORTED)
    if reported is not None and first:
        reported.add(mark)
    log.log(logging.WARNING if first else logging.DEBUG,
            "ignored modulation %s=%r: %s", key, value, why)


def add_params_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--params", metavar="FILE", default=os.environ.get("JDE_PARAMS"),
                        help="parameter YAML keyed by node, overriding the built-in "
                             "defaults value by value (env JDE_PARAMS)")
    parser.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                        help="override one parameter of this node (repeatable)")
