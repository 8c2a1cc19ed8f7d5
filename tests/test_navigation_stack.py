"""The navigation behaviour on the full multi-process stack (jde-runtime, jde-sim at an
accelerated rate and every registered schema, each its own process) on the office map.

Places come from maps/README.md. Every run is checked in sim-time terms (the schemas'
limits) with generous wall-time bounds, since the machine is shared.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
import zenoh

from harness.stack import StackClient, start_stack
from jde_runtime.transport.zenoh_session import ZenohSettings, make_config
from navigation.run_metrics import RunFigures, route_deviation, run_figures
from robot_interface.messages import Pose
from schemas.navigation_messages import NavigationStatus
from schemas.trace import read_trace
from simulator.sim_messages import MoverSpec
from tests.conftest import Processes

# Whole navigation runs on the multi-process stack: in the `slow` set (CI runs it).
pytestmark = pytest.mark.slow

RATE = 5.0  # sim s per wall s: reliable on 2 shared cores (10 adds latency at the doors)
ROBOT_RADIUS = 0.25  # m (simulator)
START = (2.0, 12.25, 0.0)  # west end of the main corridor, heading east
DESTINATIONS = {
    "close": (10.0, 12.25),  # 8 m down the corridor
    "medium": (20.0, 18.5),  # room N3, through its door
    "remote": (37.0, 3.0),  # lab E2, corridor → north-south corridor → E1 → E2
}


@pytest.fixture(scope="module")
def maps_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Where the tests write their own maps: the simulator opens maps only from the shipped
    ones and the directories it is given (--maps)."""
    return tmp_path_factory.mktemp("maps")


@pytest.fixture(scope="module")
def stack(router_endpoint: str, tmp_path_factory: pytest.TempPathFactory,
          request: pytest.FixtureRequest, maps_dir: Path):
    robot = f"nav{os.getpid()}"
    log_dir = tmp_path_factory.mktemp("stack")
    processes = Processes(router_endpoint, robot, log_dir)
    session = zenoh.open(make_config(ZenohSettings(router=router_endpoint)))
    client = StackClient(session, robot)
    failed_before = request.session.testsfailed
    try:
        start_stack(processes, "office", rate=RATE, trace_dir=str(log_dir / "traces"),
                    extra_sim_args=("--maps", str(maps_dir)))
        client.wait_ready()
        yield client, log_dir / "traces"
    finally:
        client.close()
        session.close()
        processes.stop_all()
        if request.session.testsfailed > failed_before:
            for label, _ in processes.started:
                print(f"\n----- {label} log -----\n{processes.log(label)[-3000:]}")


class Run:
    def __init__(self, status: NavigationStatus, poses: list[Pose],
                 clearances: list[tuple[float, float]], collisions: list, goal_id: int,
                 trace_dir: Path) -> None:
        self.status, self.poses, self.collisions = status, poses, collisions
        self.goal_id, self.trace_dir = goal_id, trace_dir
        self.clearance = min((d for _, d in clearances), default=math.inf) - ROBOT_RADIUS
        self.xy = np.array([(p.x, p.y) for p in poses])
        self.owners = [p.controller for p in poses]

    def figures(self, route: np.ndarray) -> RunFigures:
        return run_figures(np.array([p.stamp for p in self.poses]), self.xy,
                           np.array([p.v for p in self.poses]), self.owners, route)


def navigate(stack, goal: tuple[float, float], start=START, movers=(),
             sim_budget_s: float = 150.0) -> Run:
    client, trace_dir = stack
    client.reset(start, movers=movers)
    mark = client.mark()
    goal_id = client.send_goal(*goal)
    status = client.wait_outcome(goal_id, timeout=sim_budget_s / RATE * 2 + 30)
    return Run(status, client.since(mark, "poses"), client.since(mark, "clearances"),
               client.since(mark, "collisions"), goal_id, trace_dir)


def assert_arrival(run: Run, goal: tuple[float, float]) -> None:
    assert (run.status.phase, run.status.reason) == ("arrived", ""), run.status
    last = run.poses[-1]
    assert math.hypot(last.x - goal[0], last.y - goal[1]) < 0.6


def assert_no_contact(runs: dict[str, Run]) -> None:
    """Checked last, so that the other properties of the runs are reported first."""
    touched = {name: run.collisions for name, run in runs.items()
               if run.collisions or run.poses[-1].collisions or run.clearance <= 0.0}
    assert not touched, touched


def test_destinations_reached_mostly_under_follow_gradient(stack):
    client, _ = stack
    runs = {}
    for name, goal in DESTINATIONS.items():
        run = runs[name] = navigate(stack, goal)
        assert_arrival(run, goal)
        trace = client.trace(run.goal_id)
        assert trace.phase == "arrived" and trace.gradient is not None
        figures = run.figures(trace.gradient.route_array())
        assert figures.follow_share > 0.6, (name, figures)
        # Doors and the corridor are in the map, so in the field: VFF, which is for what the
        # map does not hold, leaves them to Follow-Gradient (it takes over at the bin below).
        assert figures.vff_share < 0.1, (name, figures)
        assert 0.9 < figures.path_ratio < 1.4, (name, figures)
        assert figures.peak_speed > 1.0, (name, figures)  # it does speed up in the open
        # The trace on disk: the same run, and its Fig. 5.
        [path] = run.trace_dir.glob(f"*-goal{run.goal_id}.npz")
        assert path.with_suffix(".png").stat().st_size > 5000
        on_disk = read_trace(path)
        assert on_disk.samples == trace.samples
        assert len(on_disk.samples_array()) > 20
        assert "follow-gradient" in on_disk.controllers
    assert_no_contact(runs)


def test_unexpected_obstacle_is_avoided_and_the_route_regained(stack):
    client, _ = stack
    goal = (14.0, 12.25)
    obstacle = (7.0, 12.1)  # across the reference route (y = 12.25), not in the map
    radius = 0.3
    run = navigate(stack, goal, movers=[MoverSpec(name="bin", shape="circle", size=[radius],
                                                  path=[list(obstacle)], speed=0.0)])
    owners = np.array(run.owners)
    gap = np.hypot(*(run.xy - obstacle).T) - radius - ROBOT_RADIUS
    near = gap < 1.0
    assert (owners[near] == "vff").any()  # VFF took control in front of it
    assert_arrival(run, goal)
    route = client.trace(run.goal_id).gradient.route_array()
    deviation = route_deviation(run.xy, route)
    assert deviation[near].max() > 0.2  # it went around, off the route
    after = (run.xy[:, 0] > obstacle[0] + 3.0) & (run.xy[:, 0] < goal[0] - 0.5)
    assert after.any() and deviation[after].mean() < 0.25, deviation[after].mean()
    assert (owners[after] == "follow-gradient").mean() > 0.8
    assert gap.min() > 0.03, gap.min()  # clear of it, not grazing (0.06-0.24 m measured)
    assert_no_contact({"bin": run})


def test_moving_obstacle_and_winding_route(stack):
    walker = MoverSpec(name="walker", shape="circle", size=[0.3],
                       path=[[12.0, 11.4], [12.0, 13.1]], speed=0.4)
    crossing = navigate(stack, DESTINATIONS["medium"], movers=[walker])
    assert_arrival(crossing, DESTINATIONS["medium"])
    # The walker across the route made Give-Way (the movers' schema) or VFF take over.
    assert {"give-way", "vff"} & set(crossing.owners), set(crossing.owners)
    winding = navigate(stack, (4.0, 2.5), sim_budget_s=180.0)
    assert_arrival(winding, (4.0, 2.5))
    assert_no_contact({"crossing": crossing, "winding": winding})


@pytest.mark.parametrize(("goal", "reason"), [
    ((3.0, 17.5), "goal_in_obstacle"),  # on the N1 table (Navigation's map check)
    ((5.0, 13.35), "goal_in_obstacle"),  # free, but closer than the robot radius to a wall
    ((45.0, 12.0), "goal_outside_map"),
])
def test_bad_goal_fails_with_its_reason_and_the_robot_stays(stack, goal, reason):
    run = navigate(stack, goal, sim_budget_s=20.0)
    assert (run.status.phase, run.status.reason) == ("failed", reason), run.status
    moved = np.hypot(*(run.xy - START[:2]).T).max()
    assert moved < 0.05, moved


def test_unreachable_goal(stack, maps_dir):
    client, _ = stack
    closed = write_closed_map(maps_dir)
    try:
        client.reset((1.0, 1.0, 0.0), map_name=str(closed))
        mark = client.mark()
        goal_id = client.send_goal(4.0, 1.0)  # behind a wall with no door
        status = client.wait_outcome(goal_id, timeout=30)
        assert (status.phase, status.reason) == ("failed", "unreachable"), status
        poses = client.since(mark, "poses")
        assert max(math.hypot(p.x - 1.0, p.y - 1.0) for p in poses) < 0.05
    finally:
        client.reset(START, map_name="office")


def write_closed_map(directory: Path) -> Path:
    """A 5 × 2 m map split by a wall at x = 2.5 m (no opening), as a map_server pair."""
    resolution, width, height = 0.05, 100, 40
    pixels = np.full((height, width), 254, np.uint8)
    pixels[:2, :] = pixels[-2:, :] = pixels[:, :2] = pixels[:, -2:] = 0
    pixels[:, 49:52] = 0
    (directory / "closed.pgm").write_bytes(
        f"P5\n{width} {height}\n255\n".encode() + pixels.tobytes())
    yaml = directory / "closed.yaml"
    yaml.write_text(f"image: closed.pgm\nmode: trinary\nresolution: {resolution}\n"
                    "origin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\n"
                    "free_thresh: 0.196\n")
    return yaml
