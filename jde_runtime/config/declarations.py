"""What each schema node declares: whether the operator may wake it as a root, the stimuli it
publishes (the router's ACL lets only it publish and serve them), and, from its parameters'
declarations (:mod:`jde_runtime.config.settings`), which of them a parent may modulate, with
their ranges.

A schema's parameters are all in its params YAML, but only a few are *modulation*: the goal a
parent hands down, not the safety margins (``security_front_reach=0`` would switch VFF off):
those declared ``modulated=True``. Each application declares its nodes in one module of its
own, exported as its plugin's ``DECLARATIONS`` (the navigation schemas:
``schemas/navigation_declarations.py``). A schema process announces its modulation ranges in
its description; the runtime refuses an activation request that
sets anything else, or a value out of range, and the schema host applies the same check to
what it receives (defence in depth for a stack without the ACL). A node without a declaration
(a custom or test schema) accepts any parameter of its file, as before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from jde_runtime.config.params import node_declarations
from jde_runtime.config.plugins import registered_declarations


@dataclass(frozen=True)
class Declaration:
    operator_root: bool = False  # the operator may wake / sleep / modulate it directly
    stimuli: tuple[str, ...] = ()  # stimulus names it publishes


def declaration(node: str) -> Declaration | None:
    """The declaration of a node (a plugin's ``DECLARATIONS``), or None (undeclared: any
    parameter of its file may be modulated, as for a custom or test schema)."""
    found = registered_declarations().get(node)
    return found if isinstance(found, Declaration) else None


def wire_ranges(node: str) -> dict[str, list[float]] | None:
    """What a parent may modulate in ``node``, as it travels in a SchemaDescription (name →
    [low, high]): its parameters declared ``modulated``; None for an undeclared node."""
    if declaration(node) is None:
        return None
    ranges = {}
    for key, item in node_declarations(node).items():
        if item.modulated:
            if item.range is None or item.range.choices:
                raise ValueError(f"{node}.{key}: a modulated parameter needs a LOW..HIGH range")
            ranges[key] = [item.range.low, item.range.high]
    return ranges


def refusals(ranges: dict[str, Any] | None, params: dict[str, Any]) -> dict[str, str]:
    """Parameter → why it may not be modulated under ``ranges`` (empty: all allowed).
    ``ranges`` is the wire form; None = undeclared (anything goes)."""
    if ranges is None:
        return {}
    problems = {}
    for name, value in params.items():
        bounds = ranges.get(name)
        if bounds is None:
            problems[name] = f"{name} is not a modulation parameter"
        elif isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            problems[name] = f"{name}={value!r} is not a number"
        elif not bounds[0] <= value <= bounds[1]:
            problems[name] = f"{name}={value!r} is outside [{bounds[0]:g}, {bounds[1]:g}]"
    return problems
