"""The layer rule of ARCHITECTURE.md, checked on the source: which room (package, or
sub-package of the framework) may import which, that no modules import each other in a circle,
and that the Compose file runs the same processes as ``jde up``."""

from __future__ import annotations

import ast
from importlib import metadata
from pathlib import Path

import pytest
import yaml

from bringup.composition import SCHEMAS, StackOptions, stack_specs

REPO = Path(__file__).resolve().parents[1]
FRAMEWORK = ("jde_runtime.wire", "jde_runtime.core", "jde_runtime.config",
             "jde_runtime.plumbing", "jde_runtime.security", "jde_runtime.transport")
"""The framework's rooms: each of jde_runtime's sub-packages is a layer of its own."""
APPLICATION = ("robot_interface", "navigation", "maps", "schemas", "simulator", "supervisor",
               "operator_tools", "bringup", "evaluation", "viewer", "ros2_bridge", "harness")
PACKAGES = FRAMEWORK + APPLICATION
_BELOW_THE_TOOLS = {"schemas", "simulator", "navigation", "maps", "robot_interface",
                    *FRAMEWORK}
ALLOWED = {
    # The framework knows no application. Its wire format and core model use each other's
    # vocabulary (states, keys, messages); security and transport each other's (a query
    # helper; the session's TLS and credentials): no module cycle either way (below).
    "jde_runtime.wire": {"jde_runtime.wire", "jde_runtime.core"},
    "jde_runtime.core": {"jde_runtime.core", "jde_runtime.wire"},
    "jde_runtime.config": {"jde_runtime.config", "jde_runtime.core", "jde_runtime.wire"},
    "jde_runtime.plumbing": {"jde_runtime.plumbing"},
    "jde_runtime.security": {"jde_runtime.security", "jde_runtime.core", "jde_runtime.wire",
                             "jde_runtime.config", "jde_runtime.transport"},
    "jde_runtime.transport": set(FRAMEWORK),
    # The robot's messages travel in the framework's wire format, and nothing else of it.
    "robot_interface": {"robot_interface", "jde_runtime.wire"},
    "navigation": {"navigation"},
    "maps": {"maps", "robot_interface", "jde_runtime.wire"},
    # Schemas act through their context: no transport, no security of their own.
    "schemas": {"schemas", "navigation", "maps", "robot_interface", "jde_runtime.wire",
                "jde_runtime.core", "jde_runtime.config", "jde_runtime.plumbing"},
    "simulator": {"simulator", "maps", "robot_interface", *FRAMEWORK},
    # A process supervisor: no Zenoh, no framework, no application.
    "supervisor": {"supervisor"},
    "operator_tools": {"operator_tools", *_BELOW_THE_TOOLS},
    "bringup": {"bringup", "supervisor", "operator_tools", *_BELOW_THE_TOOLS},
    "evaluation": {"evaluation", "bringup", "supervisor", "operator_tools", *_BELOW_THE_TOOLS},
    "viewer": {"viewer", "operator_tools", *_BELOW_THE_TOOLS},
    "ros2_bridge": {"ros2_bridge", "operator_tools", *_BELOW_THE_TOOLS},
    "harness": set(PACKAGES),
}
"""Room → the project rooms its modules may import (itself included)."""
NO_TRANSPORT = ("navigation", "schemas", "maps", "robot_interface", "supervisor",
                "jde_runtime.wire", "jde_runtime.core", "jde_runtime.config")
"""Rooms that never touch Zenoh: algorithms, messages, schema hooks that act through ctx, the
supervisor, and the framework's transport-free model, wire format and configuration."""


def room_of(module: str) -> str | None:
    """The room a dotted module name lies in (None: not the project's)."""
    parts = module.split(".")
    if parts[0] == "jde_runtime":
        return ".".join(parts[:2]) if len(parts) > 1 else None
    return parts[0] if parts[0] in PACKAGES else None


def imported_names(path: Path, module: str) -> set[str]:
    """Every dotted name ``path`` (module ``module``) imports, at any depth of the file, relative
    imports resolved; ``from a import b`` yields ``a`` and ``a.b`` (b may be a module)."""
    names = set()
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            names.add(base)
            names.update(f"{base}.{alias.name}" for alias in node.names)
    return names


def imports_of(path: Path, module: str | None = None) -> set[str]:
    """The rooms and the outside top-level modules ``path`` (module ``module``, by default
    its name in the repository) imports."""
    module = module or module_name(path)
    return {room_of(name) or name.split(".")[0] for name in imported_names(path, module)
            if name != "jde_runtime"}


def module_name(path: Path, root: Path = REPO) -> str:
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def source_files(package: str, root: Path = REPO) -> list[Path]:
    return sorted((root / package.replace(".", "/")).rglob("*.py"))


@pytest.mark.parametrize("package", PACKAGES)
def test_a_package_imports_only_the_layers_below_it(package):
    wrong = {}
    for path in source_files(package):
        forbidden = (imports_of(path) & set(PACKAGES)) - ALLOWED[package]
        if forbidden:
            wrong[str(path.relative_to(REPO))] = sorted(forbidden)
    assert source_files(package), f"no source found for {package}"
    assert wrong == {}, f"{package} imports layers above it"


def test_every_project_module_lies_in_a_room():
    """A new top-level package or framework module must be given its place in the table."""
    tops = {p.parts[0] for p in (path.relative_to(REPO) for path in REPO.glob("*/__init__.py"))}
    assert tops - {"tests", "benchmarks", "docker"} == set(APPLICATION) | {"jde_runtime"}
    loose = [p.name for p in (REPO / "jde_runtime").glob("*.py") if p.name != "__init__.py"]
    assert loose == [], "jde_runtime's modules live in its sub-packages"


def test_no_two_project_modules_share_a_file_name():
    """A module's name says what it is wherever it is read (an import, a traceback, a log):
    only the packages' ``__init__.py`` repeat."""
    seen: dict[str, list[str]] = {}
    for package in APPLICATION + ("jde_runtime",):
        for path in source_files(package):
            if path.name != "__init__.py":
                seen.setdefault(path.name, []).append(str(path.relative_to(REPO)))
    assert {name: paths for name, paths in seen.items() if len(paths) > 1} == {}


@pytest.mark.parametrize("package", NO_TRANSPORT)
def test_algorithms_and_schemas_know_no_zenoh(package):
    users = [str(p.relative_to(REPO)) for p in source_files(package) if "zenoh" in imports_of(p)]
    assert users == []


def import_graph(root: Path, packages: tuple[str, ...]) -> dict[str, set[str]]:
    """Module → the project modules it imports (a package's name stands for its __init__)."""
    files = {module_name(path, root): path for package in packages
             for path in source_files(package, root)}
    return {module: {name for name in imported_names(path, module)
                     if name in files and name != module}
            for module, path in files.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str]:
    """One import cycle of ``graph`` as [a, b, ..., a], or [] when there is none (a depth-first
    walk: a module met again while on the current path closes a cycle)."""
    on_path, done = "on the path", "done"
    state: dict[str, str] = {}
    for start in sorted(graph):
        if start in state:
            continue
        path, children = [start], [iter(sorted(graph[start]))]
        state[start] = on_path
        while children:
            child = next(children[-1], None)
            if child is None:
                children.pop()
                state[path.pop()] = done
            elif state.get(child) == on_path:
                return path[path.index(child):] + [child]
            elif child not in state:
                state[child] = on_path
                path.append(child)
                children.append(iter(sorted(graph[child])))
    return []


def test_no_import_cycle_between_the_project_modules():
    cycle = find_cycle(import_graph(REPO, PACKAGES[len(FRAMEWORK):] + ("jde_runtime",)))
    assert cycle == [], "import cycle: " + " → ".join(cycle)


def test_the_cycle_check_finds_a_cycle_through_relative_and_function_imports(tmp_path):
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("from pkg import b\n")
    (package / "b.py").write_text("def f():\n    from .c import g\n")
    (package / "c.py").write_text("import pkg.d\n")
    (package / "d.py").write_text("")
    graph = import_graph(tmp_path, ("pkg",))
    assert find_cycle(graph) == []  # a → b → c → d: a chain, no cycle
    (package / "d.py").write_text("from . import a\n")
    assert find_cycle(import_graph(tmp_path, ("pkg",))) == ["pkg.a", "pkg.b", "pkg.c", "pkg.d",
                                                            "pkg.a"]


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
    offender.write_text("def f():\n    from robot_interface.messages import LaserScan\n"
                        "    from ..transport import host\n")
    imported = imports_of(offender, "jde_runtime.core.bad") & set(PACKAGES)
    assert imported - ALLOWED["jde_runtime.core"] == {"robot_interface", "jde_runtime.transport"}
    fine = tmp_path / "fine.py"
    fine.write_text("from .states import SchemaState\nfrom jde_runtime.wire.keys import Keys\n")
    assert imports_of(fine, "jde_runtime.core.fine") & set(PACKAGES) <= ALLOWED["jde_runtime.core"]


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
            # Secure by default: each schema connects with its own role's credentials
            # (tests/test_compose_secrets.py: how they reach it).
            assert {"source": spec.name, "target": "credentials.env"} in compose[
                spec.name]["secrets"], spec.name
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
