"""Parameters declare their ranges (with units) once, in their node's settings class
(jde_runtime.config.settings), and every change of a parameter — a file, --param, a
modulation — is refused outside them. Plus the size limit of
map images."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

from jde_runtime.config import params as parameters
from jde_runtime.config.params import ParameterError
from jde_runtime.config.settings import param
from jde_runtime.core.schema import Schema
from jde_runtime.core.states import SchemaState
from maps import MapError, load_map
from tests.schema_fakes import FakeContext


def test_every_numeric_parameter_declares_its_range():
    for node, values in parameters.load_all().items():
        ranges = parameters.node_ranges(node)
        for key, value in values.items():
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                assert key in ranges, f"{node}.{key} has no range in its declaration"
                ranges[key].check(key, value)  # the default lies inside


def test_ranges_say_their_unit():
    assert str(parameters.node_ranges("navigation")["period"]) == "[0.01, 10] s"
    assert str(parameters.node_ranges("vff")["vicinity"]) == "one of 3, 5 cells"
    assert str(parameters.node_ranges("simulator")["friction"]) == "[0.001, 10]"
    assert str(parameters.node_ranges("a-toy-schema")["period"]) == "[0.001, 3600] s"


@pytest.mark.parametrize("bounds, words", [
    ({"low": 1, "high": 0}, "empty range 1..0"),
    ({"low": 0}, "give low and high, or choices, or neither"),
    ({"low": 0, "high": 1, "choices": (3, 5)}, "give low and high, or choices, or neither"),
])
def test_a_malformed_declaration_is_refused(bounds, words):
    with pytest.raises(ParameterError, match=words):
        param(**bounds)
    assert param(0, 1, "m") is not None and param(choices=(3, 5)) is not None


@pytest.mark.parametrize("override, words", [
    ("period=0", "'period' = 0.0 is outside its range [0.01, 10] s"),
    ("vicinity=4", "'vicinity' = 4 is outside its range one of 3, 5 cells"),
    ("v_max=.nan", "'v_max' must be a finite number"),
    ("goal_id=-1", "'goal_id' = -1 is outside its range [0, 1000000000000]"),
    ("v_max=fast", "'v_max' expects a float"),
])
def test_an_override_outside_its_range_is_refused(override, words):
    with pytest.raises(ParameterError) as error:
        parameters.apply_overrides(parameters.node_params("vff"), [override], node="vff")
    assert words in str(error.value) and "\n" not in str(error.value)


def test_a_parameter_file_outside_the_ranges_is_refused(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text("vff:\n  window: 0\n")
    with pytest.raises(ParameterError, match=r"mine.yaml: vff: parameter 'window' = 0.0 is "
                                             r"outside its range \[0.01, 100\] m"):
        parameters.load_all(path)
    path.write_text("vff:\n  window: 2.0\n")
    assert parameters.load_all(path)["vff"]["window"] == 2.0
    path.write_text("vff:\n  windw: 2.0\n")  # a typo of a declared node's key
    with pytest.raises(ParameterError, match="mine.yaml: vff: unknown parameter 'windw'"):
        parameters.load_all(path)
    path.write_text("my-schema:\n  anything: 2\n")  # an undeclared (custom) node takes any
    assert parameters.load_all(path)["my-schema"] == {"anything": 2}


class Periodic(Schema):
    node = "vff"


def test_a_modulation_outside_its_range_is_logged_once_and_ignored(caplog):
    ctx = FakeContext(Periodic, "vff", parameters.node_params("vff"))
    ctx.setup()
    with caplog.at_level(logging.WARNING, logger="jde.vff"):
        for _ in range(5):  # a parent repeating a bad modulation every period
            ctx.command(SchemaState.ACTIVE, {"period": 0, "vicinity": 4, "window": 2.0})
    assert ctx.schema.params["period"] == 0.1 and ctx.schema.params["vicinity"] == 5
    assert ctx.schema.params["window"] == 2.0  # the good value of the same command applies
    refused = [r.getMessage() for r in caplog.records if "ignored modulation" in r.getMessage()]
    assert refused == [
        "ignored modulation period=0: parameter 'period' = 0.0 is outside its range "
        "[0.01, 10] s",
        "ignored modulation vicinity=4: parameter 'vicinity' = 4 is outside its range "
        "one of 3, 5 cells"]
    for now in (0.0, 0.1, 0.2):  # and the period grid goes on at the old period
        assert ctx.tick(now)


def test_a_map_image_above_the_size_limit_is_refused(tmp_path):
    # A header claiming 30000 × 30000 pixels and almost no data: refused from the header,
    # before anything is decoded or allocated.
    for name, (width, height) in {"huge": (30000, 30000), "wide": (6000, 5000)}.items():
        (tmp_path / f"{name}.pgm").write_bytes(f"P5\n{width} {height}\n255\n".encode()
                                               + bytes(1000))
        (tmp_path / f"{name}.yaml").write_text(
            f"image: {name}.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\n"
            "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
        with pytest.raises(MapError, match=f"image {name}.pgm is .*above the limit of "
                                           "25,000,000 cells"):
            load_map(tmp_path / f"{name}.yaml")


@pytest.mark.parametrize("line, words", [
    ("origin: [1.0e+308, 0, 0]", "origin must lie within"),
    ("resolution: 1.0e-9", "resolution must be in [0.0001, 100] m per cell"),
])
def test_map_numbers_the_wire_would_refuse_are_refused_at_load(tmp_path, line, words):
    source = Path(load_map("small").source)  # the shipped small map, one line edited
    text = source.read_text()
    key = line.split(":")[0]
    lines = [entry for entry in text.splitlines() if not entry.startswith(key + ":")]
    (tmp_path / "m.yaml").write_text("\n".join([*lines, line]) + "\n")
    (tmp_path / "small.pgm").write_bytes(source.with_suffix(".pgm").read_bytes())
    with pytest.raises(MapError) as error:
        load_map(tmp_path / "m.yaml")
    assert words in str(error.value)


def test_a_huge_map_description_is_refused_unread(tmp_path):
    path = tmp_path / "huge.yaml"
    path.write_text("# padding\n" * 500_000)  # 5 MB: e.g. a SimReset naming a log file
    with pytest.raises(MapError, match="above the limit of 4,194,304 for a YAML description"):
        load_map(path)
