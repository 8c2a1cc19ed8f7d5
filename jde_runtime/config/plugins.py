"""How application packages plug into the framework, which imports none of them by name.

A package declares itself in the ``jde.plugins`` entry-point group of its distribution
(``pyproject.toml``), naming a module that may define:

* ``SCHEMAS`` — schema name → ``"module:Class"``, in the order a stack starts them;
* ``PARAMS`` — the file name, inside that module's package, of its nodes' parameter YAML;
* ``PARAMETERS`` — node → its :class:`jde_runtime.config.settings.Settings` class, the one
  declaration of each parameter in that file (type, range with unit, modulated or not);
* ``DECLARATIONS`` — node → :class:`jde_runtime.config.declarations.Declaration` (what a parent may
  modulate, whether the operator may wake it, the stimuli it publishes).
"""

from __future__ import annotations

import functools
from importlib import metadata
from importlib.resources import files
from importlib.resources.abc import Traversable
from types import ModuleType

GROUP = "jde.plugins"


@functools.cache
def plugin_modules() -> tuple[ModuleType, ...]:
    """The modules of every installed plugin, ordered by entry-point name."""
    points = sorted(metadata.entry_points(group=GROUP), key=lambda point: point.name)
    return tuple(point.load() for point in points)


def registered_schemas() -> dict[str, str]:
    """Every plugin's schemas: name → ``"module:Class"``, in start order."""
    schemas: dict[str, str] = {}
    for module in plugin_modules():
        schemas.update(getattr(module, "SCHEMAS", {}))
    return schemas


def registered_declarations() -> dict[str, object]:
    """Every plugin's schema declarations: node → Declaration."""
    declared: dict[str, object] = {}
    for module in plugin_modules():
        declared.update(getattr(module, "DECLARATIONS", {}))
    return declared


def registered_parameters() -> dict[str, type]:
    """Every plugin's parameter declarations: node → Settings class."""
    declared: dict[str, type] = {}
    for module in plugin_modules():
        declared.update(getattr(module, "PARAMETERS", {}))
    return declared


def parameter_files() -> list[Traversable]:
    """The parameter YAML files the plugins ship, in plugin order."""
    return [files(module.__name__).joinpath(module.PARAMS)
            for module in plugin_modules() if getattr(module, "PARAMS", None)]
