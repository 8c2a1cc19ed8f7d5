"""The schemas that ``jde-schema NAME`` can start: those the plugins register, by name, or
any ``module:Class``."""

from __future__ import annotations

import importlib

from jde_runtime.config.plugins import registered_schemas
from jde_runtime.core.schema import Schema


def resolve(spec: str) -> type[Schema]:
    """A registered schema name, or ``module:Class``, → the schema class."""
    registered = registered_schemas()
    target = registered.get(spec, spec)
    module_name, sep, class_name = target.partition(":")
    if not sep:
        known = ", ".join(sorted(registered)) or "none"
        raise ValueError(f"unknown schema {spec!r} (registered: {known}; or use module:Class)")
    try:
        cls = getattr(importlib.import_module(module_name), class_name)
    except (ImportError, AttributeError) as error:
        raise ValueError(f"cannot load schema class {target!r}: {error}") from None
    if not (isinstance(cls, type) and issubclass(cls, Schema)):
        raise ValueError(f"{target} is not a Schema subclass")
    return cls
