"""The layer rule of ARCHITECTURE.md, checked on the source: which package may import which,
and that the Compose file runs the same processes as ``jde up``."""

from __future__ import annotations

import ast
from importlib import metadata
from pathlib import Path

import pytest
import yaml

from services.launch import SCHEMAS, StackOptions, stack_specs

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("jde_runtime", "navigation", "maps", "schemas", "simulator", "services", "viewer",
            "ros2_bridge", "harness")
ALLOWED = {
    "jde_runtime": {"jde_runtime"},
    "navigation": {"navigation"},
    "maps": {"maps", "jde_runtime"},
    "schemas": {"schemas", "navigation", "maps", "jde_runtime"},
    "simulator": {"simulator", "maps", "jde_runtime"},
    "services": {"services", "schemas", "simulator", "navigation", "maps", "jde_runtime"},
    "viewer": {"viewer", "services", "schemas", "simulator", "navigation", "maps",
               "jde_runtime"},
    "ros2_bridge": {"ros2_bridge", "services", "schemas", "simulator", "navigation", "maps",
                    "jde_runtime"},
    "harness": set(PACKAGES),
}
"""Package → the project packages its modules may import (itself included)."""
NO_TRANSPORT = ("navigation", "schemas", "maps")
"""Packages that never touch Zenoh: algorithms, and schema hooks that act through ctx."""


def imports_of(path: Path) -> set[str]:
    """Top-level names of every module ``path`` imports (at any depth of the file)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def source_files(package: str) -> list[Path]:
    return sorted((REPO / package).rglob("*.py"))


@pytest.mark.parametrize("package", PACKAGES)
def test_a_package_imports_only_the_layers_below_it(package):
    wrong = {}
    for path in source_files(package):
        forbidden = (imports_of(path) & set(PACKAGES)) - ALLOWED[package]
        if forbidden:
            wrong[str(path.relative_to(REPO))] = sorted(forbidden)
    assert source_files(package), f"no source found for {package}"
    assert wrong == {}, f"{package} imports layers above it"


@pytest.mark.parametrize("package", NO_TRANSPORT)
def test_algorithms_and_schemas_know_no_zenoh(package):
    users = [str(p.relative_to(REPO)) for p in source_files(package) if "zenoh" in imports_of(p)]
    assert users == []


ROS_MODULES = {"rclpy", "sensor_msgs", "nav_msgs", "geometry_msgs", "std_msgs", "tf2_msgs",
               "visualization_msgs", "rosgraph_msgs", "diagnostic_msgs", "builtin_interfaces"}


@pytest.mark.parametrize("package", PACKAGES)
def test_no_module_imports_ros_by_a_statement(package):
    """rclpy and the messages are loaded by ros2_bridge.ros alone, by name, when a ROS command
    runs: the project imports and works without the ros2 extra."""
    users = {str(p.relative_to(REPO)): sorted(imports_of(p) & ROS_MODULES)
             for p in source_files(package) if imports_of(p) & ROS_MODULES}
    assert users == {}


def test_the_layer_check_catches_a_framework_module_importing_an_application_one(tmp_path):
    offender = tmp_path / "bad.py"
    offender.write_text("def f():\n    from simulator.engine import Simulation\n")
    assert (imports_of(offender) & set(PACKAGES)) - ALLOWED["jde_runtime"] == {"simulator"}


def _console_scripts() -> dict[str, str]:
    """Console script name → the module it runs (from the installed distribution)."""
    points = metadata.distribution("jde-nav").entry_points
    return {p.name: p.value.split(":")[0] for p in points if p.group == "console_scripts"}


def test_compose_runs_the_processes_of_jde_up():
    compose = yaml.safe_load((REPO / "compose.yaml").read_text())["services"]
    scripts = _console_scripts()
    specs = stack_specs(StackOptions(router="tcp/router:7447", robot="robot",
                                     external_router=True))
    assert [spec.name for spec in specs] == ["runtime", "sim", *SCHEMAS]
    assert set(compose) == {"router", *(spec.name for spec in specs)}
    for spec in specs:
        command = compose[spec.name]["command"]
        assert scripts[command[0]] == spec.module, spec.name
        # The arguments that change behaviour are the same (the endpoint and robot come from
        # the environment in Compose; map and rate from variables).
        stack_args = [a for a in spec.args if a not in ("--router", "tcp/router:7447",
                                                        "--robot", "robot")]
        if spec.name in SCHEMAS:
            assert command[1:] == stack_args, spec.name
            # Secure by default: each schema connects with its own role's credentials.
            assert "${JDE_SECRETS:-./secrets}/" + f"{spec.name}.env" in compose[
                spec.name]["env_file"], spec.name
        else:
            assert set(stack_args) <= set(command[1:]), spec.name


# What an engine may refuse a container (rootless Docker, Podman, hosted runners): a file
# that asks for one of them does not start at all there.
REFUSABLE = ("ulimits", "cap_add", "privileged", "sysctls", "devices", "security_opt")


def test_compose_asks_nothing_an_engine_may_refuse_and_the_realtime_override_is_apart():
    compose = yaml.safe_load((REPO / "compose.yaml").read_text())["services"]
    asked = {(name, key) for name, service in compose.items() for key in REFUSABLE
             if key in service}
    assert not asked, f"compose.yaml asks for {sorted(asked)}: put it in an override file"
    override = yaml.safe_load((REPO / "compose.rt.yaml").read_text())["services"]
    # The override only raises the rtprio limit, of services the stack has, and of the ones
    # whose parameters take a real-time priority.
    assert set(override) <= set(compose)
    assert {"router", "runtime", "sim", "follow-gradient", "vff"} <= set(override)
    for name, service in override.items():
        assert service == {"ulimits": {"rtprio": 99}}, name
