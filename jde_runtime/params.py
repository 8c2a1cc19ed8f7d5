"""Parameters of every node, from one YAML file keyed by node name, with CLI overrides.

The defaults live in ``jde_runtime/params.yaml`` (units in its comments); ``--params FILE``
replaces it, and ``--param key=value`` overrides single values of the node being started.
"""

from __future__ import annotations

import argparse
import os
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

DEFAULTS_FILE = "params.yaml"


class ParameterError(ValueError):
    """A parameter file or override that cannot be used."""


def load_all(path: str | os.PathLike[str] | None = None) -> dict[str, dict[str, Any]]:
    """Every node's parameters: the shipped defaults, or the YAML file at ``path``."""
    if path is None:
        text = resources.files("jde_runtime").joinpath(DEFAULTS_FILE).read_text()
        source = "built-in defaults"
    else:
        try:
            text = Path(path).read_text()
        except OSError as error:
            raise ParameterError(f"cannot read parameter file {path}: {error.strerror}") from None
        source = str(path)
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
    type of the default (an int default also accepts a float)."""
    result = dict(params)
    for text in overrides:
        key, value = parse_override(text)
        if key in result:
            value = _coerce(key, value, result[key])
        elif strict:
            known = ", ".join(sorted(result)) or "none"
            raise ParameterError(f"unknown parameter {key!r} (known: {known})")
        result[key] = value
    return result


def _coerce(key: str, value: Any, default: Any) -> Any:
    if isinstance(default, bool):
        if isinstance(value, bool):
            return value
    elif isinstance(default, (int, float)):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return type(default)(value) if isinstance(default, float) else value
    elif isinstance(default, str):
        return str(value)
    elif isinstance(default, list):
        if isinstance(value, list):
            return value
    elif default is None:
        return value
    raise ParameterError(f"parameter {key!r} expects a {type(default).__name__}, got {value!r}")


def add_params_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--params", metavar="FILE", default=os.environ.get("JDE_PARAMS"),
                        help="parameter YAML keyed by node (env JDE_PARAMS; default: built-in)")
    parser.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                        help="override one parameter of this node (repeatable)")
