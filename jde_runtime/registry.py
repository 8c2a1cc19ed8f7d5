"""The schemas that ``jde-schema NAME`` can start, by name."""

from __future__ import annotations

import importlib

from jde_runtime.schema import Schema

SCHEMAS = {
    "navigation": "schemas.navigation:Navigation",
    "build-gradient": "schemas.build_gradient:BuildGradient",
    "follow-gradient": "schemas.follow_gradient:FollowGradient",
    "vff": "schemas.vff:VFF",
}


def resolve(spec: str) -> type[Schema]:
    """A registered schema name, or ``module:Class``, → the schema class."""
    target = SCHEMAS.get(spec, spec)
    module_name, sep, class_name = target.partition(":")
    if not sep:
        known = ", ".join(sorted(SCHEMAS))
        raise ValueError(f"unknown schema {spec!r} (registered: {known}; or use module:Class)")
    try:
        cls = getattr(importlib.import_module(module_name), class_name)
    except (ImportError, AttributeError) as error:
        raise ValueError(f"cannot load schema class {target!r}: {error}") from None
    if not (isinstance(cls, type) and issubclass(cls, Schema)):
        raise ValueError(f"{target} is not a Schema subclass")
    return cls
