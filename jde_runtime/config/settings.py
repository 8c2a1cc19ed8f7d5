"""One declaration per parameter, and the typed settings a node reads them through.

A node's parameters are the fields of one frozen dataclass, a :class:`Settings`: the field's
annotation is the parameter's type, its :func:`param` its range with unit, whether a parent may
modulate it and what it means::

    @dataclass(frozen=True)
    class FollowSettings(Settings):
        period: float = param(0.01, 10, "s")
        vicinity: int = param(choices=(3, 5), unit="cells")
        goal_id: int = param(0, 1e12, modulated=True)

Its value (the shipped default) is in the node's section of the parameter YAML, where a user
reads and edits it beside its comment; the loader (:mod:`jde_runtime.config.params`) checks
every section against its class (an unknown key, a missing one, a wrong type or a value out of
range is a one-line error), and ``--param``, a modulation, the schema host, the runtime and
the router's ACL all read the ranges from these declarations: there is no second range. A
node reads its values as ``Settings.from_params(params)``: typed attributes, not strings
looked up in a dict.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from dataclasses import dataclass
from typing import Any, Generic, Protocol, TypeVar, overload

META = "jde.param"  # the field metadata key of a declaration


class ParameterError(ValueError):
    """A parameter file, override or declaration that cannot be used."""


@dataclass(frozen=True)
class Range:
    """The allowed values of one numeric parameter: ``low``..``high`` (both included) or one
    of ``choices``, in ``unit`` ("" = dimensionless)."""

    low: float = -math.inf
    high: float = math.inf
    choices: tuple[float, ...] = ()
    unit: str = ""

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


def _number(value: float) -> str:
    """A bound as written: 9007199254740992 rather than 9.0072e+15."""
    return str(int(value)) if value.is_integer() and abs(value) < 1e17 else f"{value:g}"


@dataclass(frozen=True)
class Param:
    """The declaration of one parameter. ``range`` None: any value of its type (text, a
    switch), or, for a node's own field, the range every node declares for that name."""

    kind: tuple[type, ...] = ()  # the accepted types (from the field's annotation)
    range: Range | None = None
    modulated: bool = False  # a parent may change it while the node runs
    doc: str = ""

    def check(self, key: str, value: Any) -> Any:
        """``value`` as this parameter's (an int where a float is declared becomes a float),
        or ParameterError naming ``key``."""
        if not (value is None and type(None) in self.kind):
            if float in self.kind and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            if not isinstance(value, self.kind) or (isinstance(value, bool)
                                                    and bool not in self.kind):
                names = " or ".join(k.__name__ for k in self.kind)
                raise ParameterError(f"parameter {key!r} expects a {names}, got {value!r}")
        if self.range is not None:
            self.range.check(key, value)
        return value


def param(low: float | None = None, high: float | None = None, unit: str = "", *,
          choices: tuple[float, ...] = (), modulated: bool = False, doc: str = "") -> Any:
    """A settings field declaring its parameter: ``low``..``high`` (both included) or one of
    ``choices``, in ``unit``; no bounds, no range. The field has no default: the value is the
    YAML's."""
    if (low is None) != (high is None) or (choices and low is not None):
        raise ParameterError("param: give low and high, or choices, or neither")
    bounds = None
    if low is not None and high is not None:
        if not low <= high:
            raise ParameterError(f"param: empty range {low}..{high}")
        bounds = Range(low=float(low), high=float(high), unit=unit)
    elif choices:
        bounds = Range(choices=tuple(float(c) for c in choices), unit=unit)
    return dataclasses.field(metadata={META: Param(range=bounds, modulated=modulated,
                                                   doc=doc)})


S = TypeVar("S", bound="Settings")


@dataclass(frozen=True)
class Settings:
    """The base of a node's typed settings (subclasses are frozen dataclasses of
    :func:`param` fields)."""

    @classmethod
    def declared(cls) -> dict[str, Param]:
        """Parameter name → its declaration, in field order."""
        return _declared(cls)

    @classmethod
    def from_params(cls: type[S], params: typing.Mapping[str, Any]) -> S:
        """The settings from a node's (already checked) parameters; other keys (the robot's,
        a schema's period when not declared) are ignored, a missing one is an error."""
        values = {}
        for name, declared in cls.declared().items():
            if name not in params:
                raise ParameterError(f"{cls.__name__}: missing parameter {name!r}")
            value = params[name]
            if float in declared.kind and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            values[name] = value
        return cls(**values)

    @classmethod
    def of(cls: type[S], params: typing.Mapping[str, Any]) -> S:
        """:meth:`from_params`, built again only when ``params`` differ from the last call's:
        a schema reads its settings on its motor path every iteration, and its parameters
        change only with a modulation (comparing them costs a fraction of building them)."""
        last = _LAST.get(cls)
        if last is not None and last[0] == params:
            return typing.cast(S, last[1])
        settings = cls.from_params(params)
        _LAST[cls] = (dict(params), settings)
        return settings


_LAST: dict[type, tuple[dict[str, Any], Settings]] = {}  # class → (parameters, settings)

S_co = TypeVar("S_co", bound=Settings, covariant=True)  # a subclass may narrow its settings


class HasParams(Protocol):
    """What :class:`SettingsOf` reads: a schema's current parameters."""

    @property
    def params(self) -> typing.Mapping[str, Any]: ...


class SettingsOf(Generic[S_co]):
    """A schema's parameters, typed (modulations included), as a class attribute::

        class FollowGradient(FieldDriver):
            settings = SettingsOf(FollowGradientSettings)

    ``self.settings`` is then ``FollowGradientSettings.of(self.params)``, and a type checker
    sees it as a ``FollowGradientSettings`` (a subclass may narrow its parent's class)."""

    def __init__(self, kind: type[S_co]) -> None:
        self.kind = kind

    @overload
    def __get__(self, schema: None, owner: type | None = None) -> SettingsOf[S_co]: ...

    @overload
    def __get__(self, schema: HasParams, owner: type | None = None) -> S_co: ...

    def __get__(self, schema: HasParams | None,
                owner: type | None = None) -> SettingsOf[S_co] | S_co:
        if schema is None:
            return self
        return self.kind.of(schema.params)


@functools.cache
def _declared(cls: type[Settings]) -> dict[str, Param]:
    hints = typing.get_type_hints(cls)
    declared = {}
    for item in dataclasses.fields(cls):
        found = item.metadata.get(META)
        if not isinstance(found, Param):
            raise ParameterError(f"{cls.__name__}.{item.name}: not declared with param()")
        declared[item.name] = dataclasses.replace(found, kind=_kinds(hints[item.name]))
    return declared


def _kinds(annotation: Any) -> tuple[type, ...]:
    if isinstance(annotation, types.UnionType) or typing.get_origin(annotation) is typing.Union:
        return tuple(k for arg in typing.get_args(annotation) for k in _kinds(arg))
    if annotation is None or annotation is type(None):
        return (type(None),)
    return (typing.get_origin(annotation) or annotation,)
