"""One declaration per parameter: the YAML files and the declarations cannot drift apart, and
one range changed in a declaration is the range of the loader, ``--param``, a schema's
modulation, the schema host's check, the description the runtime checks requests against and
the runtime itself."""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Iterator
from importlib import resources

import pytest
import yaml

import schemas.navigation_parameters
from jde_runtime.config import params as parameters
from jde_runtime.config.declarations import refusals, wire_ranges
from jde_runtime.config.plugins import parameter_files
from jde_runtime.config.settings import ParameterError, param
from jde_runtime.core.hierarchy import RequestRefused
from jde_runtime.core.schema import Schema
from jde_runtime.core.states import SchemaState
from jde_runtime.security.identity import Owner
from jde_runtime.security.ownership import Ownership
from jde_runtime.transport import schema_cli
from jde_runtime.wire.codec import DropCounter
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import ActivationRequest, SchemaDescription
from schemas.navigation_parameters import NavigationSettings
from tests.schema_fakes import FakeContext


@pytest.fixture
def fresh_declarations() -> Iterator[None]:
    """The declarations and shipped values read again in the test, and again after it."""
    parameters.node_declarations.cache_clear()
    parameters._shipped.cache_clear()
    yield
    parameters.node_declarations.cache_clear()
    parameters._shipped.cache_clear()


def shipped_sections() -> dict[str, dict[str, object]]:
    """Every shipped YAML file's sections, as written."""
    sections: dict[str, dict[str, object]] = {}
    for source in [resources.files("jde_runtime.config").joinpath("params.yaml"),
                   *parameter_files()]:
        for node, values in yaml.safe_load(source.read_text()).items():
            sections.setdefault(node, {}).update(values)
    return sections


def test_every_yaml_key_has_a_declaration_and_every_declaration_a_value():
    declared = parameters.declared_nodes()
    sections = shipped_sections()
    assert set(sections) == set(declared)
    for node, values in sections.items():
        assert set(values) == set(declared[node].declared()), node
        for key, value in values.items():  # and each value is its declared type, in range
            assert declared[node].declared()[key].check(key, value) == value


@pytest.mark.parametrize("edit, words", [
    (lambda text: text.replace("  stuck_progress: 0.5", "  stuck_progres: 0.5"),
     "'stuck_progres' is not declared"),
    (lambda text: text.replace("  settle_speed: 0.02", "  # settle_speed: 0.02"),
     "navigation: no value for settle_speed"),
    (lambda text: text.replace("  settle_speed: 0.02", "  settle_speed: fast"),
     "'settle_speed' expects a float, got 'fast'"),
    (lambda text: text.replace("  settle_speed: 0.02", "  settle_speed: 11.0"),
     r"'settle_speed' = 11.0 is outside its range \[0, 10\] m/s"),
    (lambda text: text + "ranges:\n  navigation:\n    period: 0.01..10 s\n",
     "ranges: no declaration of the node"),
])
def test_a_shipped_file_that_drifts_from_the_declarations_is_refused(
        tmp_path, monkeypatch, fresh_declarations, edit, words):
    files = parameter_files()
    navigation = next(f for f in files if "navigation:" in f.read_text())
    assert parameters.load_all()["navigation"]["settle_speed"] == 0.02  # as shipped: loads
    edited = tmp_path / "params.yaml"
    edited.write_text(edit(navigation.read_text()))
    monkeypatch.setattr(parameters, "parameter_files",
                        lambda: [edited if f == navigation else f for f in files])
    parameters._shipped.cache_clear()
    with pytest.raises(ParameterError, match=words) as error:
        parameters.load_all()
    assert "\n" not in str(error.value)


@dataclasses.dataclass(frozen=True)
class NarrowNavigation(NavigationSettings):
    """Navigation with one range changed: goal_timeout_s within 1..500 s (was 1..86400)."""

    goal_timeout_s: float = param(1, 500, "s", modulated=True)


class NavigationLike(Schema):
    node = "navigation"


def test_one_range_changed_in_its_declaration_is_seen_everywhere(
        tmp_path, monkeypatch, capsys, fresh_declarations, caplog):
    assert parameters.node_ranges("navigation")["goal_timeout_s"].high == 86_400  # as shipped
    monkeypatch.setitem(schemas.navigation_parameters.PARAMETERS, "navigation", NarrowNavigation)
    parameters.node_declarations.cache_clear()
    inside, outside = 400.0, 600.0  # both inside the shipped range
    words = "'goal_timeout_s' = 600.0 is outside its range [1, 500] s"

    # The loader: a --params file.
    path = tmp_path / "mine.yaml"
    path.write_text(f"navigation:\n  goal_timeout_s: {outside}\n")
    with pytest.raises(ParameterError, match=r"outside its range \[1, 500\] s"):
        parameters.load_all(path)
    path.write_text(f"navigation:\n  goal_timeout_s: {inside}\n")
    assert parameters.load_all(path)["navigation"]["goal_timeout_s"] == inside

    # --param: what every CLI applies, and jde-schema's one-line refusal (exit 2).
    defaults = parameters.node_params("navigation")
    with pytest.raises(ParameterError, match=r"outside its range \[1, 500\] s"):
        parameters.apply_overrides(defaults, [f"goal_timeout_s={outside}"], node="navigation")
    assert parameters.apply_overrides(defaults, [f"goal_timeout_s={inside}"],
                                      node="navigation")["goal_timeout_s"] == inside
    with pytest.raises(SystemExit) as exited:
        schema_cli.main(["navigation", "--param", f"goal_timeout_s={outside}"])
    assert exited.value.code == 2 and words in capsys.readouterr().err

    # A modulation, as every schema host's lifecycle merges it: ignored outside, applied inside.
    ctx = FakeContext(NavigationLike, "navigation", parameters.node_params("navigation"))
    ctx.setup()
    with caplog.at_level(logging.WARNING, logger="jde.navigation"):
        ctx.command(SchemaState.ACTIVE, {"goal_timeout_s": outside})
    assert ctx.schema.params["goal_timeout_s"] == 300.0
    assert any(words in record.getMessage() for record in caplog.records)
    ctx.command(SchemaState.ACTIVE, {"goal_timeout_s": inside})
    assert ctx.schema.params["goal_timeout_s"] == inside

    # The schema host's own check and the description it announces (SchemaDescription).
    announced = wire_ranges("navigation")
    assert announced is not None and announced["goal_timeout_s"] == [1.0, 500.0]
    assert "goal_timeout_s" in refusals(announced, {"goal_timeout_s": outside})
    assert refusals(announced, {"goal_timeout_s": inside}) == {}
    description = SchemaDescription.decode(SchemaDescription(
        name="navigation", kind="actuation", period=0.2, modulatable=announced).encode())

    # The runtime: a request checked against the description it received.
    runtime = Ownership(None, Keys("t"), DropCounter(logging.getLogger("t")),  # type: ignore[arg-type]
                        lambda key, payload: None)
    runtime.schemas.claim("navigation", [Owner("navigation", "z", "i", description=description)])
    with pytest.raises(RequestRefused, match=r"goal_timeout_s=600.0 is outside \[1, 500\]"):
        runtime.check_policy(ActivationRequest(requester="", target="navigation",
                                               action="modulate",
                                               params={"goal_timeout_s": outside}))
    runtime.check_policy(ActivationRequest(requester="", target="navigation", action="modulate",
                                           params={"goal_timeout_s": inside}))


def test_settings_follow_their_parameters_changed_in_place():
    params = parameters.node_params("navigation")
    first = NavigationSettings.of(params)
    assert first.goal_timeout_s == params["goal_timeout_s"]
    assert NavigationSettings.of(params) is first  # unchanged: not built again
    params["goal_timeout_s"] = 40.0  # as a modulation merges it: the same dict, changed
    assert NavigationSettings.of(params).goal_timeout_s == 40.0
