"""Property tests (hypothesis): random and extreme values into every decoder and into the hosts'
loops. Nothing may raise out of them: a decoder returns a bounded, self-consistent message or
raises MalformedMessage; the lifecycle and the in-process loop take any clock, command,
modulation and (valid but extreme) sensor message and keep going."""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import types
import typing
from pathlib import Path
from typing import Any

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import jde_runtime.wire.runtime_messages
import robot_interface.messages
import schemas.navigation_messages
import simulator.sim_messages
from harness.local import LocalRuntime
from harness.toy_schemas import ToyChild, ToyParent, ToyPerception
from jde_runtime.config.params import node_params, node_ranges
from jde_runtime.config.plugins import registered_schemas
from jde_runtime.config.registry import resolve
from jde_runtime.core.hierarchy import RequestRefused
from jde_runtime.core.states import SchemaState
from jde_runtime.wire.codec import (
    MAX_FLOAT,
    MAX_INT,
    MAX_STAMP,
    MalformedMessage,
    Message,
    ParamsDict,
)
from jde_runtime.wire.keys import Keys
from robot_interface.messages import LaserScan, Pose
from simulator.engine import reset_request
from simulator.sim_messages import SimReset
from tests.schema_fakes import FakeContext

MESSAGE_MODULES = {module.__name__ for module in (jde_runtime.wire.runtime_messages,
                                                  robot_interface.messages,
                                                  schemas.navigation_messages,
                                                  simulator.sim_messages)}


def message_types() -> list[type[Message]]:
    found, todo = [], list(Message.__subclasses__())
    while todo:
        cls = todo.pop()
        todo.extend(cls.__subclasses__())
        if cls.__module__ in MESSAGE_MODULES:
            found.append(cls)
    return sorted(found, key=lambda cls: cls.__name__)


MESSAGES = message_types()
EXTREME_FLOATS = [1e308, -1e308, 1.7976931348623157e308, 5e-324, -0.0, 1e16, -1e16, MAX_STAMP + 1,
                  math.inf, -math.inf, math.nan, 2.0 ** 53, 1e-300]
EXTREME_INTS = [0, -1, 2 ** 53 + 1, 2 ** 63 - 1, -(2 ** 63), 2 ** 64 - 1, 10 ** 12]
floats = st.one_of(st.floats(), st.sampled_from(EXTREME_FLOATS),
                   st.floats(-1e3, 1e3, allow_nan=False))
ints = st.one_of(st.integers(-(2 ** 63), 2 ** 64 - 1), st.sampled_from(EXTREME_INTS),
                 st.integers(0, 1000))
leaves = st.one_of(st.none(), st.booleans(), ints, floats, st.text(max_size=20),
                   st.binary(max_size=64))
wild = st.recursive(leaves, lambda inner: st.one_of(
    st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=8), inner, max_size=5)),
    max_leaves=20)


def value_for(annotation: Any, meta: typing.Mapping[str, Any], depth: int = 0) -> st.SearchStrategy:
    """Values for one field: mostly of the right kind and inside its declared range (so that
    validation goes deep and the cross-field checks are reached), sometimes anything."""
    origin = typing.get_origin(annotation)
    low, high = meta.get("range", (None, None))
    if annotation is ParamsDict:
        typed = st.dictionaries(st.text(min_size=1, max_size=8),
                                st.one_of(floats, ints, st.booleans(), st.text(max_size=8),
                                          st.lists(floats, max_size=4)), max_size=6)
    elif origin is list:
        (element,) = typing.get_args(annotation)
        inner = {"range": meta["range"]} if "range" in meta else {}
        typed = st.lists(value_for(element, inner, depth + 1), max_size=4)
    elif origin in (typing.Union, types.UnionType):
        (inner,) = [arg for arg in typing.get_args(annotation) if arg is not type(None)]
        typed = st.one_of(st.none(), value_for(inner, meta, depth + 1))
    elif isinstance(annotation, type) and issubclass(annotation, Message):
        typed = objects_of(annotation, depth + 1) if depth < 2 else st.just({})
    elif annotation is float:
        inside = st.floats(-1e3 if low is None else low, 1e3 if high is None else high)
        typed = st.one_of(inside, inside, floats)
    elif annotation is int:
        start = 0 if low is None else int(low)
        typed = st.one_of(st.integers(start, start + 64), ints)
    elif annotation is bool:
        typed = st.booleans()
    elif annotation is bytes:
        typed = st.one_of(st.binary(max_size=256),
                          st.integers(0, 64).map(lambda n: bytes(4 * n)))
    else:
        choices = sorted(meta.get("choices", ()))
        typed = st.sampled_from(choices) if choices else st.text(max_size=20)
    return st.one_of(*[typed] * 6, wild)


def objects_of(cls: type[Message], depth: int = 0) -> st.SearchStrategy:
    """Maps with the fields of ``cls``: the required ones mostly there, the others maybe."""
    hints = typing.get_type_hints(cls)
    required, optional = {}, {}
    for item in dataclasses.fields(cls):  # type: ignore[arg-type]
        has_default = (item.default is not dataclasses.MISSING
                       or item.default_factory is not dataclasses.MISSING)
        (optional if has_default else required)[item.name] = value_for(
            hints[item.name], item.metadata, depth)
    whole = st.fixed_dictionaries(required, optional=optional)
    return st.one_of(whole, whole, whole, st.fixed_dictionaries({}, optional={
        **required, **optional}))


def assert_bounded(message: Message) -> None:
    """Every number a decoded message holds is finite and bounded; arrays match shapes."""
    for item in dataclasses.fields(message):  # type: ignore[arg-type]
        value = getattr(message, item.name)
        values = value if isinstance(value, list) else [value]
        for element in values:
            for number in (element if isinstance(element, list) else [element]):
                if isinstance(number, Message):
                    assert_bounded(number)
                elif isinstance(number, float):
                    assert math.isfinite(number) and abs(number) <= MAX_FLOAT, item.name
                elif isinstance(number, int) and not isinstance(number, bool):
                    assert abs(number) <= MAX_INT, item.name
    for name in dir(message):
        if name.endswith("_array"):
            getattr(message, name)()  # never raises on a decoded message


@pytest.mark.parametrize("cls", MESSAGES, ids=lambda cls: cls.__name__)
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_every_decoder_returns_a_bounded_message_or_refuses(cls, data):
    raw = data.draw(st.one_of(
        st.binary(max_size=512),
        objects_of(cls).map(lambda obj: msgpack.packb(obj, use_bin_type=True)),
        wild.map(lambda obj: msgpack.packb(obj, use_bin_type=True))))
    try:
        message = cls.decode(raw)
    except MalformedMessage:
        return
    assert isinstance(message, cls)
    assert_bounded(message)
    assert cls.decode(message.encode()) == message


def test_every_message_type_is_covered():
    names = {cls.__name__ for cls in MESSAGES}
    assert {"Clock", "SimReset", "GradientField", "LaserScan", "OccupancyGrid",
            "SchemaCommand", "MoverSpec", "RunTrace"} <= names


# --- the hosts' loops -----------------------------------------------------------------------
class HookFailures(logging.Handler):
    """Collects the exceptions the lifecycle caught in schema hooks."""

    def __init__(self) -> None:
        super().__init__(logging.ERROR)
        self.failures: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        if record.exc_info:
            self.failures.append(self.format(record))


@pytest.fixture
def hook_failures():
    handler = HookFailures()
    logger = logging.getLogger("jde")
    logger.addHandler(handler)
    try:
        yield handler.failures
    finally:
        logger.removeHandler(handler)


STATES = list(SchemaState)
clocks = st.one_of(st.floats(), st.sampled_from(EXTREME_FLOATS), st.floats(0, 100))
poses = st.builds(Pose, stamp=st.floats(0, MAX_STAMP), x=st.floats(-1e6, 1e6),
                  y=st.floats(-1e6, 1e6), theta=st.floats(-1e3, 1e3), v=st.floats(-1e3, 1e3),
                  w=st.floats(-1e3, 1e3))


def scans(count: int = 8) -> st.SearchStrategy:
    ranges = st.lists(st.floats(0.0, 8.0, width=32), min_size=count, max_size=count)
    return st.builds(lambda stamp, values, x, y, theta: LaserScan(
        stamp=stamp, seq=1, angle_min=-1.5, angle_increment=3.0 / count, range_max=8.0,
        count=count, ranges=np.asarray(values, "<f4").tobytes(), x=x, y=y, theta=theta),
        st.floats(0, MAX_STAMP), ranges, st.floats(-1e6, 1e6), st.floats(-1e6, 1e6),
        st.floats(-1e3, 1e3))


def modulations(keys: list[str]) -> st.SearchStrategy:
    return st.dictionaries(st.sampled_from([*keys, "bogus"]), wild, max_size=4)


def lifecycle_program(keys: list[str]) -> st.SearchStrategy:
    keyed = Keys("fake")
    operation = st.one_of(
        st.tuples(st.just("command"), st.sampled_from(STATES), modulations(keys)),
        st.tuples(st.just("tick"), clocks),
        st.tuples(st.just("restart")),
        st.tuples(st.just("feed"), st.just(keyed.pose), poses),
        st.tuples(st.just("feed"), st.just(keyed.laser), scans()),
    )
    return st.lists(operation, min_size=1, max_size=25)


def assert_params_in_range(ctx: FakeContext, node: str) -> None:
    for key, allowed in node_ranges(node).items():
        if key in ctx.schema.params:
            allowed.check(key, ctx.schema.params[key])  # raises when out of range


SCHEMA_TYPES = [(name, resolve(name)) for name in registered_schemas()] + [
    ("toy-child", ToyChild), ("toy-parent", ToyParent), ("toy-perception", ToyPerception)]


@pytest.mark.parametrize("name, cls", SCHEMA_TYPES, ids=[name for name, _ in SCHEMA_TYPES])
@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_the_lifecycle_takes_any_clock_command_and_modulation(name, cls, data, tmp_path,
                                                              hook_failures):
    params = node_params(cls.node) if cls.node else {
        "period": 0.05, "ready_file": str(tmp_path / "ready"), "v": 0.5, "children": "a",
        "priority": "a"}
    if "trace_dir" in params:
        params["trace_dir"] = str(tmp_path / "traces")
    ctx = FakeContext(cls, name, dict(params))
    ctx.setup()
    for operation in data.draw(lifecycle_program(sorted(params))):
        if operation[0] == "command":
            ctx.command(operation[1], operation[2])
        elif operation[0] == "tick":
            ctx.time = operation[1]
            ctx.tick(operation[1])
        elif operation[0] == "restart":
            ctx.restart_period_grid()
        else:
            ctx.feed(operation[1], operation[2])
        assert_params_in_range(ctx, cls.node or name)
    assert hook_failures == []


def local_program() -> st.SearchStrategy:
    """Mostly what an operator would do on the small map (10 × 8 m), with wild values mixed
    in: goals, modulations, resets, extreme sensor messages, runs of up to 3 s."""
    keys = Keys("local")

    def sometimes_wild(plausible: st.SearchStrategy) -> st.SearchStrategy:
        return st.one_of(plausible, plausible, plausible, wild)

    goal = st.fixed_dictionaries(
        {"goal_x": sometimes_wild(st.floats(0.5, 9.5)),
         "goal_y": sometimes_wild(st.floats(0.5, 7.5)),
         "goal_id": sometimes_wild(st.integers(1, 1000))},
        optional={"period": wild, "goal_timeout_s": wild, "proximity_threshold": wild})
    target = st.sampled_from(["navigation"] * 4 + [*registered_schemas(), "ghost"])
    operation = st.one_of(
        st.tuples(st.just("request"), target,
                  st.sampled_from(["wake", "wake", "modulate", "sleep", "explode"]), goal),
        st.tuples(st.just("reset"), st.lists(sometimes_wild(st.floats(0.5, 7.5)).filter(
            lambda v: isinstance(v, float)), min_size=3, max_size=3)),
        st.tuples(st.just("deliver"), st.just(keys.pose), poses),
        st.tuples(st.just("deliver"), st.just(keys.laser), scans(180)),
        st.tuples(st.just("run"), st.floats(0.0, 5.0)),
    )
    return st.lists(operation, min_size=1, max_size=12)


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(program=local_program())
def test_the_in_process_loop_takes_any_request_reset_and_sensor_message(program, tmp_path,
                                                                        hook_failures):
    runtime = LocalRuntime.registered(traces=Path(tmp_path) / "traces")
    runtime.reset(reset_request("small", (1.5, 1.5, 0.0)))
    for operation in program:
        kind = operation[0]
        if kind == "request":
            with contextlib.suppress(RequestRefused):  # the hierarchy's rules say no
                runtime.request(operation[1], operation[2], **operation[3])
        elif kind == "reset":
            try:
                runtime.reset(SimReset(pose=operation[1]))
            except ValueError as refused:
                assert "reset refused" in str(refused)
        elif kind == "deliver":
            runtime.deliver(operation[1], operation[2])
        else:
            runtime.run_until(lambda: False, operation[1])
    runtime.run_until(lambda: False, 0.3)
    assert hook_failures == []
