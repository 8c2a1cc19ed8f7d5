"""Parameters of every node, from YAML keyed by node name, with CLI overrides, and the one
rule every change of a parameter obeys (``--param``, a file, a modulation): its declared type
and range.

The values: the runtime's ``jde_runtime/config/params.yaml`` plus the file each plugin ships
(see :mod:`jde_runtime.config.plugins`), units in their comments. ``--params FILE`` (one YAML
keyed by node) overrides any of them value by value; ``--param key=value`` one value of the
node being started.

What each parameter is (type, range with unit, whether a parent may modulate it) is declared
once, as a field of the node's :class:`jde_runtime.config.settings.Settings` (the framework's
in :mod:`jde_runtime.config.runtime_settings` and :mod:`jde_runtime.config.robot_body`, a
plugin's in its ``PARAMETERS``); :func:`node_declarations` is every reader's view of them.
The shipped files are checked against them once per process: an unknown key, a declared one
without a value, a wrong type or a value out of range is a one-line :class:`ParameterError`.
A value outside its range is refused like a value of the wrong type: ``--param`` and a file
with a one-line error, a modulation with one warning (and ignored).
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import functools
import logging
import math
import os
from collections.abc import Callable, Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from jde_runtime.config.plugins import parameter_files, registered_parameters
from jde_runtime.config.robot_body import PREFIX, ROBOT_NODE, RobotSpec, prefixed
from jde_runtime.config.runtime_settings import EveryNode, RuntimeSettings
from jde_runtime.config.settings import Param, ParameterError, Range, Settings

DEFAULTS_FILE = "params.yaml"
MAX_REPORTED = 256  # distinct refused modulations logged per schema; later ones at debug

Ranges = Mapping[str, Range]


def declared_nodes() -> dict[str, type[Settings]]:
    """Node → the settings class that declares its parameters (the framework's, then every
    plugin's)."""
    return {"runtime": RuntimeSettings, ROBOT_NODE: RobotSpec, **registered_parameters()}


@functools.cache
def node_declarations(node: str) -> dict[str, Param]:
    """Every parameter ``node`` may have → its declaration: the names every node may have
    (:class:`EveryNode`), the robot's as ``robot.<key>``, and the node's own (a field declared
    without a range takes :class:`EveryNode`'s). Read by the loader, ``--param``, modulation,
    the schema host, the runtime and the ACL (through
    :func:`jde_runtime.config.declarations.wire_ranges`)."""
    every = EveryNode.declared()
    declared = dict(every)
    if node != ROBOT_NODE:
        declared.update({PREFIX + key: item for key, item in RobotSpec.declared().items()})
    own = declared_nodes().get(node)
    for key, item in (own.declared() if own else {}).items():
        if item.range is None and key in every:
            item = dataclasses.replace(item, range=every[key].range)
        declared[key] = item
    return declared


def node_ranges(node: str) -> dict[str, Range]:
    """The declared ranges of ``node``'s parameters (those for every node included)."""
    return {key: item.range for key, item in node_declarations(node).items()
            if item.range is not None}


def load_all(path: str | os.PathLike[str] | None = None) -> dict[str, dict[str, Any]]:
    """Every node's parameters: the shipped defaults, overridden value by value by the YAML
    file at ``path`` when given (each of its values obeys :func:`coerce` and the ranges; a
    declared node takes only its declared keys)."""
    data = copy.deepcopy(_shipped())
    if path is None:
        return data
    try:
        text = Path(path).read_text()
    except OSError as error:
        raise ParameterError(f"cannot read parameter file {path}: {error.strerror}") from None
    nodes = declared_nodes()
    for node, values in _parse(text, str(path)).items():
        defaults = data.setdefault(node, {})
        declared = node_declarations(node)
        for key, value in values.items():
            if key in defaults or key in declared:
                try:
                    value = coerce(key, value, defaults.get(key), declared[key].range
                                   if key in declared else None)
                except ParameterError as error:
                    raise ParameterError(f"{path}: {node}: {error}") from None
            elif node in nodes:
                raise ParameterError(f"{path}: {node}: unknown parameter {key!r}")
            defaults[key] = value
    return data


@functools.cache
def _shipped() -> dict[str, dict[str, Any]]:
    """The shipped values, checked against the declarations once per process."""
    data: dict[str, dict[str, Any]] = {}
    for source in [resources.files(__package__).joinpath(DEFAULTS_FILE), *parameter_files()]:
        for node, values in _parse(source.read_text(), str(source)).items():
            data.setdefault(node, {}).update(values)
    nodes = declared_nodes()
    for node in sorted(set(nodes) | set(data)):
        if node not in nodes:
            raise ParameterError(f"shipped parameters of {node}: no declaration of the node")
        declared, values = node_declarations(node), data.setdefault(node, {})
        for key, value in values.items():
            if key not in declared:
                raise ParameterError(f"shipped parameters of {node}: {key!r} is not declared")
            try:
                values[key] = declared[key].check(key, value)
            except ParameterError as error:
                raise ParameterError(f"shipped default of {node}: {error}") from None
        missing = [key for key in nodes[node].declared() if key not in values]
        if missing:
            raise ParameterError(f"shipped parameters of {node}: no value for "
                                 f"{', '.join(missing)}")
    return data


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
