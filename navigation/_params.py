"""Build parameter dataclasses from a params.yaml section (the single source of defaults)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, TypeVar

T = TypeVar("T")


def from_mapping(cls: type[T], mapping: Mapping[str, Any]) -> T:
    """An instance of dataclass ``cls`` from the keys of ``mapping`` that are its fields.

    Other keys (e.g. a schema's ``period``) are ignored; a missing field raises ValueError
    naming it, so a params file lacking a value fails loudly instead of using a code default.
    """
    names = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
    missing = [n for n in names if n not in mapping]
    if missing:
        raise ValueError(f"{cls.__name__}: missing parameter(s) {', '.join(missing)}")
    return cls(**{n: mapping[n] for n in names})
