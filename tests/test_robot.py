"""One robot description: the ``robot:`` section reaches every node as ``robot.<key>``, and
the simulator's body, the planner's inflation, VFF's rectangle and guard and the speed
limits all derive from it; a scenario file's ``robot:`` is the whole stack's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bringup.composition import SCHEMAS, StackOptions, stack_specs
from harness.local import LocalRuntime
from harness.local_stack import navigate
from jde_runtime.config.params import ParameterError, apply_overrides, node_params
from jde_runtime.config.robot_body import RobotSpec, overrides
from schemas.body import follow_params, planner_params, vff_params
from simulator.engine import SimConfig
from simulator.scenario import ScenarioError, load_scenarios, read_robot


def test_every_node_sees_the_robot_section():
    for node in ("simulator", "build-gradient", "vff", "follow-gradient", "navigation"):
        params = node_params(node)
        assert RobotSpec.from_params(params) == RobotSpec.from_section(node_params("robot"))
    assert "robot.radius" not in node_params("robot")


def test_bad_robot_values_are_refused():
    shipped = node_params("robot")
    assert RobotSpec.from_section(shipped).radius == shipped["radius"]
    with pytest.raises(ValueError, match="robot.radius"):
        RobotSpec.from_section({**shipped, "radius": 0.0})
    with pytest.raises(ValueError, match="unknown robot key"):
        RobotSpec.from_section({**shipped, "wheels": 4})
    with pytest.raises(ValueError, match="missing robot key.*brake"):
        RobotSpec.from_section({key: v for key, v in shipped.items() if key != "brake"})
    with pytest.raises(ParameterError, match="expects a float"):
        apply_overrides(node_params("vff"), ["robot.radius=wide"])


def test_sizes_derive_from_the_radius():
    small = apply_overrides(node_params("vff"), ["robot.radius=0.2", "robot.max_speed=1.0"])
    big = apply_overrides(node_params("vff"), ["robot.radius=0.4"])
    for params, radius in ((small, 0.2), (big, 0.4)):
        vff = vff_params(params)
        assert vff.guard.radius == radius
        assert vff.way_half_width == pytest.approx(radius + params["way_margin"])
        assert vff.security.half_width == pytest.approx(radius + params["security_side_margin"])
        assert vff.security.front == pytest.approx(radius + params["security_front_reach"])
        planner = planner_params(apply_overrides(node_params("build-gradient"),
                                                 [f"robot.radius={radius}"]))
        assert planner.robot_radius == pytest.approx(
            radius + node_params("build-gradient")["inflation_margin"])
        sim = SimConfig.from_params(apply_overrides(node_params("simulator"),
                                                    [f"robot.radius={radius}"]))
        assert sim.robot.radius == radius
    assert vff_params(small).drive.v_max <= 1.0  # within the robot's top speed
    assert follow_params(apply_overrides(node_params("follow-gradient"),
                                         ["robot.max_speed=1.0"])).drive.v_max == 1.0


def test_the_least_clearance_is_the_floor_of_every_margin():
    from schemas.body import give_way_params

    def margins(clearance: float) -> tuple[float, float, float, float]:
        body = [f"robot.clearance={clearance}", "robot.radius=0.2"]
        vff = vff_params(apply_overrides(node_params("vff"), body))
        planner = planner_params(apply_overrides(node_params("build-gradient"), body))
        give_way = give_way_params(apply_overrides(node_params("give-way"), body))
        return (planner.robot_radius - 0.2, vff.guard.margin, vff.contact_guard.margin,
                give_way.static_margin)

    own = (node_params("build-gradient")["inflation_margin"], node_params("vff")["guard_margin"],
           node_params("vff")["arc_margin"], node_params("give-way")["static_margin"])
    assert margins(0.001) == pytest.approx(own)  # below every margin: each keeps its own
    assert margins(0.3) == pytest.approx((0.3,) * 4)  # above: every one keeps the clearance
    with pytest.raises(ParameterError):
        apply_overrides(node_params("vff"), ["robot.clearance=5"])  # outside 0.001..1 m


def write_scenarios(path: Path, robot: str) -> Path:
    path.write_text(f"robot: {robot}\nscenarios:\n  - name: a\n    map: office\n"
                    "    start: [2.0, 12.25, 0.0]\n    goal: [7.0, 12.25]\n    timeout_s: 60\n")
    return path


def test_a_scenario_robot_is_passed_to_every_process(tmp_path):
    scenario = write_scenarios(tmp_path / "s.yaml", "{radius: 0.2, max_speed: 1.5}")
    assert read_robot(scenario) == {"radius": 0.2, "max_speed": 1.5}
    assert load_scenarios(scenario).robot_radius == 0.2
    specs = stack_specs(StackOptions(router="tcp/127.0.0.1:7447", robot="r",
                                     scenario=str(scenario)))
    given = {spec.name: [spec.args[i + 1] for i, arg in enumerate(spec.args) if arg == "--param"]
             for spec in specs}
    for name in ("sim", *SCHEMAS):
        assert {"robot.radius=0.2", "robot.max_speed=1.5"} <= set(given[name]), name
    # Without a scenario robot nothing is added (compose.yaml runs the same commands).
    plain = stack_specs(StackOptions(router="tcp/127.0.0.1:7447", robot="r"))
    assert not any("--param" in spec.args for spec in plain)


def test_a_bad_scenario_robot_names_the_key(tmp_path):
    with pytest.raises(ScenarioError, match="robot: unknown key.*legs"):
        read_robot(write_scenarios(tmp_path / "s.yaml", "{legs: 2}"))
    with pytest.raises(ScenarioError, match="robot.radius: expected a positive number"):
        load_scenarios(write_scenarios(tmp_path / "s.yaml", "{radius: -1}"))


def test_a_bigger_robot_does_not_take_the_narrow_passage(tmp_path):
    """N1 → N2: a 0.25 m robot goes through the 0.95 m passage; a 0.45 m one (0.9 m wide,
    0.55 m inflated) is planned round by the corridor, with the body it is simulated with."""
    paths = {}
    for radius in (0.25, 0.45):
        runtime = LocalRuntime.registered(traces=tmp_path, robot={"radius": radius})
        assert runtime.sim.config.robot.radius == radius
        assert runtime.hosted["vff"].schema.params["robot.radius"] == radius
        run = navigate(runtime, "office", (6.5, 19.475, 0.0), (9.5, 19.475), 90.0)
        assert (run.status.phase, run.status.reason) == ("arrived", ""), (radius, run.status)
        assert not run.collisions
        paths[radius] = run.xy
    assert paths[0.25][:, 1].min() > 18.5  # straight through the passage
    assert paths[0.45][:, 1].min() < 13.6  # down through N1's door into the corridor
    assert np.hypot(*np.diff(paths[0.45], axis=0).T).sum() > 10.0


def test_overrides_text():
    assert overrides({"radius": 0.2}) == ["robot.radius=0.2"]
