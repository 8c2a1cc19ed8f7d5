"""Parameters of every node, from YAML keyed by node name, with CLI overrides, and the one
type rule every change of a parameter obeys (``--param``, a file, a modulation).

The defaults: the runtime's ``jde_runtime/params.yaml`` plus the file each plugin ships (see
:mod:`jde_runtime.plugins`), units in their comments. ``--params FILE`` (one YAML keyed by node)
overrides any of them value by value; ``--param key=value`` one value of the node being started.
"""

from __future__ import annotations

import argparse
import logging
import os
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from jde_runtime.plugins import parameter_files

DEFAULTS_FILE = "params.yaml"


class ParameterError(ValueError):
    """A parameter file or override that cannot be used."""


def load_all(path: str | os.PathLike[str] | None = None) -> dict[str, dict[str, Any]]:
    """Every node's parameters: the shipped defaults, overridden value by value by the YAML
    file at ``path`` when given."""
    data: dict[str, dict[str, Any]] = {}
    defaults = [resources.files("jde_runtime").joinpath(DEFAULTS_FILE), *parameter_files()]
    for source in defaults:
        for node, values in _parse(source.read_text(), str(source)).items():
            data.setdefault(node, {}).update(values)
    if path is not None:
        try:
            text = Path(path).read_text()
        except OSError as error:
            raise ParameterError(f"cannot read parameter file {path}: {error.strerror}") from None
        for node, values in _parse(text, str(path)).items():
            data.setdefault(node, {}).update(values)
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
    """The parameters of ``node`` (an empty map when the file has no section for it)."""
    return dict(load_all(path).get(node, {}))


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
                    *, strict: bool = True) -> dict[str, Any]:
    """Return ``params`` updated with ``key=value`` overrides; unknown keys are an error
    when ``strict`` (a typo must not silently keep the default), and a value must keep the
    type of the default (see :func:`coerce`)."""
    result = dict(params)
    for text in overrides:
        key, value = parse_override(text)
        if key in result:
            value = coerce(key, value, result[key])
        elif strict:
            known = ", ".join(sorted(result)) or "none"
            raise ParameterError(f"unknown parameter {key!r} (known: {known})")
        result[key] = value
    return result


def coerce(key: str, value: Any, default: Any) -> Any:
    """``value`` as a new value of the parameter ``key`` whose default is ``default``, or
    ParameterError. The one type rule: a bool takes a bool; a number takes a number (a float
    parameter stays a float; an int one takes integral values only); a string takes any
    scalar, as text; a list takes a list; a parameter without a default takes anything."""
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


def merge_params(params: dict[str, Any], updates: dict[str, Any],
                 log: logging.Logger) -> dict[str, Any]:
    """Apply modulation ``updates`` to ``params`` in place and return what changed: unknown
    keys and values that :func:`coerce` refuses are logged and ignored."""
    changed = {}
    for key, value in updates.items():
        if key not in params:
            log.warning("ignored unknown parameter %s=%r", key, value)
            continue
        try:
            value = coerce(key, value, params[key])
        except ParameterError as error:
            log.warning("ignored %s=%r: %s", key, value, error)
            continue
        if value != params[key]:
            changed[key] = value
    params.update(changed)
    if changed:
        log.info("modulated: %s", changed)
    return changed


def add_params_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--params", metavar="FILE", default=os.environ.get("JDE_PARAMS"),
                        help="parameter YAML keyed by node, overriding the built-in "
                             "defaults value by value (env JDE_PARAMS)")
    parser.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                        help="override one parameter of this node (repeatable)")
