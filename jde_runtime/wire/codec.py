"""Validated msgpack encoding of the message dataclasses (:mod:`jde_runtime.wire.
runtime_messages`, :mod:`robot_interface.messages`, the applications' own).

Contract: ``Message.decode(raw)`` either returns a fully checked instance or raises
:class:`MalformedMessage`. Every field is checked against its annotation (``float`` accepts
ints but never bools, NaN or infinities; ``str`` and ``bytes`` are bounded in length; lists are
bounded in length and checked element by element; nested messages are checked recursively),
and against the limits a field declares with :func:`checked_field` (``low``/``high``: a numeric
range; ``choices``: the allowed strings; ``max_len``: a length). Unknown keys are rejected, so
a wrong message on a key never half-decodes. The checks of each type are resolved once, on its
first use.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
import time
import types
import typing
from typing import Any, ClassVar, Self

import msgpack
import numpy as np

MAX_STR = 256
MAX_LIST = 100_000
MAX_PARAMS = 64

# Bounds of the physical quantities on the wire, far beyond any real use and far inside
# float64: a product or a square of two such numbers cannot overflow, and a clock stamp divided
# by the smallest period (1 ms) stays an exact integer grid index (< 2**52).
MAX_STAMP = 1e11  # s: a schema clock, sim time or (wall clock) time since the Unix epoch
MAX_WALL = 1e11  # s since the Unix epoch (year 5138), for time.time() stamps
MAX_COORD = 1e6  # m, world coordinates
MAX_SPEED = 1e3  # m/s or rad/s, measured speeds
MAX_ANGLE = 1e3  # rad, an unwrapped heading
MAX_INT = 2 ** 53  # counts, ids, sequence numbers: exact as floats too
MAX_FLOAT = 1e12  # any float field without a range of its own
STAMP = {"low": 0.0, "high": MAX_STAMP}
WALL = {"low": 0.0, "high": MAX_WALL}
COORD = {"low": -MAX_COORD, "high": MAX_COORD}
SPEED = {"low": -MAX_SPEED, "high": MAX_SPEED}
ANGLE = {"low": -MAX_ANGLE, "high": MAX_ANGLE}
COUNT = {"low": 0, "high": MAX_INT}

Scalar = bool | int | float | str
ParamValue = Scalar | list[float] | list[list[float]]  # numbers, a vector, rows (a polygon)


class MalformedMessage(ValueError):
    """A payload that is not a valid message of the expected type."""


def checked_field(default: Any = dataclasses.MISSING, *, low: float | None = None,
                  high: float | None = None, choices: typing.Iterable[str] | None = None,
                  max_len: int | None = None) -> Any:
    """A dataclass field with validation limits (numeric range, allowed strings, length)."""
    metadata: dict[str, Any] = {}
    if low is not None or high is not None:
        metadata["range"] = (low, high)
    if choices is not None:
        metadata["choices"] = frozenset(choices)
    if max_len is not None:
        metadata["max_len"] = max_len
    if isinstance(default, (list, dict)):
        return dataclasses.field(default_factory=lambda: type(default)(default), metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def _check_params(value: Any, where: str) -> dict[str, ParamValue]:
    if not isinstance(value, dict):
        raise MalformedMessage(f"{where}: expected a map of parameters")
    if len(value) > MAX_PARAMS:
        raise MalformedMessage(f"{where}: more than {MAX_PARAMS} parameters")
    for key, item in value.items():
        if not isinstance(key, str) or not key or len(key) > 64:
            raise MalformedMessage(f"{where}: bad parameter name {key!r}")
        if isinstance(item, list):
            _check_numbers(item, f"{where}.{key}", rows=True)
        elif isinstance(item, str):
            if len(item) > MAX_STR * 4:
                raise MalformedMessage(f"{where}.{key}: string too long")
        elif isinstance(item, bool):
            pass
        elif isinstance(item, (int, float)):
            _check_scalar(item, float, f"{where}.{key}")
            _check_bounded(item, f"{where}.{key}")
        else:
            raise MalformedMessage(f"{where}.{key}: unsupported parameter type")
    return value


def _check_numbers(item: list, where: str, rows: bool) -> None:
    """A list of at most 64 bounded numbers, or (``rows``) of such lists."""
    if len(item) > 64:
        raise MalformedMessage(f"{where}: list too long")
    for element in item:
        if rows and isinstance(element, list):
            _check_numbers(element, where, rows=False)
        else:
            _check_bounded(_check_scalar(element, float, where), where)


def _check_scalar(value: Any, kind: type, where: str) -> Any:
    if kind is bool:
        if not isinstance(value, bool):
            raise MalformedMessage(f"{where}: expected a boolean")
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise MalformedMessage(f"{where}: expected an integer")
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise MalformedMessage(f"{where}: expected a number")
        try:
            number = float(value)
        except OverflowError:  # an integer beyond float64
            raise MalformedMessage(f"{where}: number too large") from None
        if not math.isfinite(number):
            raise MalformedMessage(f"{where}: not a finite number")
        return number
    if kind is str:
        if not isinstance(value, str):
            raise MalformedMessage(f"{where}: expected a string")
        return value
    if kind is bytes:
        if not isinstance(value, (bytes, bytearray)):
            raise MalformedMessage(f"{where}: expected bytes")
        return bytes(value)
    raise TypeError(f"unsupported field type {kind}")


def _check_bounded(value: Any, where: str) -> Any:
    """The default bound of a number field without a range of its own."""
    limit = MAX_INT if isinstance(value, int) else MAX_FLOAT
    if not -limit <= value <= limit:
        raise MalformedMessage(f"{where}: {value!r} outside [{-limit:g}, {limit:g}]")
    return value


Checker = typing.Callable[[Any, str], Any]  # (value, where) → the checked value


def _checker(annotation: Any, meta: typing.Mapping[str, Any]) -> Checker:
    """The check of one field, resolved once per message type (its annotation and limits do
    not change): decoding then runs only the checks of that field, which matters on the
    motor path, where a process that slept runs each line of Python several times slower."""
    origin = typing.get_origin(annotation)
    if annotation is ParamsDict:
        return _check_params
    if origin is list:
        (element_type,) = typing.get_args(annotation)
        limit = meta.get("max_len", MAX_LIST)
        # A range (and a set of choices) given for a list holds for each of its elements.
        element = _checker(element_type, {k: v for k, v in meta.items()
                                          if k in ("range", "choices")})

        def check_list(value: Any, where: str) -> list[Any]:
            if not isinstance(value, list):
                raise MalformedMessage(f"{where}: expected a list")
            if len(value) > limit:
                raise MalformedMessage(f"{where}: list too long")
            return [element(item, f"{where}[{i}]") for i, item in enumerate(value)]
        return check_list
    if origin in (typing.Union, types.UnionType):
        options = [arg for arg in typing.get_args(annotation) if arg is not type(None)]
        if len(options) != 1:
            raise TypeError("only optional (X | None) unions are supported")
        inner = _checker(options[0], meta)
        return lambda value, where: None if value is None else inner(value, where)
    if isinstance(annotation, type) and issubclass(annotation, Message):
        return annotation.from_obj
    return _scalar_checker(annotation, meta)


def _scalar_checker(kind: type, meta: typing.Mapping[str, Any]) -> Checker:
    if kind not in (bool, int, float, str, bytes):
        raise TypeError(f"unsupported field type {kind}")
    max_len = meta.get("max_len", MAX_STR) if kind in (str, bytes) else None
    choices = meta.get("choices")
    low, high = meta.get("range", (None, None))
    bounded = kind in (int, float)  # the default bound also closes a half-open range
    # The usual value passes one comparison chain; anything else (an int for a float, NaN,
    # out of range, too long) takes the full check below, which says what is wrong.
    limit = MAX_INT if kind is int else MAX_FLOAT
    floor = -limit if low is None else max(low, -limit)
    ceiling = limit if high is None else min(high, limit)
    ranged = low is not None or high is not None

    def check(value: Any, where: str) -> Any:
        if type(value) is kind:
            if bounded:
                if floor <= value <= ceiling:
                    return value
            elif not ranged and (max_len is None or len(value) <= max_len) and (
                    choices is None or value in choices):
                return value
        checked = _check_scalar(value, kind, where)
        if max_len is not None and len(checked) > max_len:
            raise MalformedMessage(f"{where}: too long ({len(checked)})")
        if choices is not None and checked not in choices:
            raise MalformedMessage(f"{where}: {checked!r} is not one of {sorted(choices)}")
        if (low is not None and checked < low) or (high is not None and checked > high):
            raise MalformedMessage(f"{where}: {checked} outside [{low}, {high}]")
        if bounded:
            _check_bounded(checked, where)
        return checked
    return check


class ParamsDict(dict):
    """Annotation marker: a map of modulation parameters (name → scalar or list of numbers)."""


class Message:
    """Base of every message: a dataclass that encodes to and decodes from checked msgpack."""

    MAX_BYTES: ClassVar[int] = 64 * 1024

    def encode(self) -> bytes:
        return msgpack.packb(self.to_obj(), use_bin_type=True)

    def to_obj(self) -> dict[str, Any]:
        result = {}
        for item in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, item.name)
            if isinstance(value, Message):
                value = value.to_obj()
            elif isinstance(value, tuple):
                value = list(value)
            elif isinstance(value, list) and value and isinstance(value[0], Message):
                value = [element.to_obj() for element in value]
            result[item.name] = value
        return result

    @classmethod
    def decode(cls, raw: bytes) -> Self:
        if len(raw) > cls.MAX_BYTES:
            raise MalformedMessage(f"{cls.__name__}: payload of {len(raw)} bytes is too large")
        try:
            obj = msgpack.unpackb(raw, raw=False, strict_map_key=True)
        except Exception as error:  # msgpack raises several unrelated exception types
            raise MalformedMessage(f"{cls.__name__}: not msgpack ({error})") from None
        return cls.from_obj(obj, cls.__name__)

    @classmethod
    def from_obj(cls, obj: Any, where: str) -> Self:
        if not isinstance(obj, dict):
            raise MalformedMessage(f"{where}: expected a map")
        names, fields = _plan(cls)
        unknown = obj.keys() - names
        if unknown:
            raise MalformedMessage(f"{where}: unknown fields {sorted(map(str, unknown))}")
        values = {}
        for name, check, has_default in fields:
            if name not in obj:
                if not has_default:
                    raise MalformedMessage(f"{where}: missing field {name!r}")
                continue
            values[name] = check(obj[name], f"{where}.{name}")
        try:
            message = cls(**values)
            message.check()
        except (TypeError, ValueError) as error:
            raise MalformedMessage(f"{where}: {error}") from None
        return message

    def check(self) -> None:
        """Raise ValueError when fields that depend on each other disagree (e.g. an array's
        bytes and its shape); runs on every decoded message. Nothing to check by default."""


Plan = tuple[frozenset[str], list[tuple[str, Checker, bool]]]
_PLANS: dict[type, Plan] = {}


def _plan(cls: type) -> Plan:
    """A message type's field names and, per field, (name, its check, has a default)."""
    if cls not in _PLANS:
        hints = typing.get_type_hints(cls)
        fields = dataclasses.fields(cls)  # type: ignore[arg-type]
        _PLANS[cls] = (frozenset(item.name for item in fields), [
            (item.name, _checker(hints[item.name], item.metadata),
             item.default is not dataclasses.MISSING
             or item.default_factory is not dataclasses.MISSING)
            for item in fields])
    return _PLANS[cls]


class DropCounter:
    """Counts rejected payloads per key and logs at most one line per key per interval."""

    def __init__(self, logger: logging.Logger, interval_s: float = 5.0,
                 what: str = "invalid message", level: int = logging.WARNING) -> None:
        self._logger = logger
        self._what = what
        self._level = level
        self._interval_s = interval_s
        self._lock = threading.Lock()
        self._counts: dict[str, int] = {}
        self._last_log: dict[str, float] = {}
        self.total = 0

    def drop(self, key: str, reason: str) -> None:
        with self._lock:
            self.total += 1
            self._counts[key] = self._counts.get(key, 0) + 1
            now = time.monotonic()
            if now - self._last_log.get(key, -math.inf) < self._interval_s:
                return
            self._last_log[key] = now
            count = self._counts[key]
        self._logger.log(self._level, "dropped %s on %s (%d so far): %s", self._what, key,
                         count, reason[:200])


def decode_or_drop(message_type: type[Message], raw: bytes, key: str,
                   drops: DropCounter) -> Message | None:
    """Decode ``raw`` as ``message_type``; on failure count it in ``drops`` and return None."""
    try:
        return message_type.decode(raw)
    except MalformedMessage as error:
        drops.drop(key, str(error))
        return None


# Arrays travel as raw little-endian bytes with their shape beside them, never as lists of
# floats.
def pack_array(array: np.ndarray, dtype: str = "<f4") -> bytes:
    """Raw little-endian bytes of ``array`` (the shape travels in the message)."""
    return np.ascontiguousarray(array, dtype=dtype).tobytes()


def unpack_array(raw: bytes, shape: tuple[int, ...], dtype: str = "<f4") -> np.ndarray:
    """Inverse of :func:`pack_array`; raises ValueError when the size does not match."""
    expected = math.prod(shape) * np.dtype(dtype).itemsize
    if len(raw) != expected:
        raise ValueError(f"array of {len(raw)} bytes does not match shape {shape} {dtype}")
    return np.frombuffer(raw, dtype=dtype).reshape(shape)
