"""The secure navigation stack attacked from outside: a real router (hosted by the runtime,
with the users file, hence the ACL), the simulator and every registered schema as real
processes under their own roles, and attackers holding other roles' credentials, or none."""

from __future__ import annotations

import logging
import threading
from collections.abc import Iterator

import numpy as np
import pytest
import zenoh

from jde_runtime.security.identity import ReplyGate
from jde_runtime.transport.zenoh_session import ZenohSettings
from jde_runtime.wire.keys import OPERATOR
from jde_runtime.wire.runtime_messages import ActivationRequest, StateChange
from robot_interface.messages import OccupancyGrid
from tests.conftest import wait_until
from tests.secure_stack import (
    GOAL,
    START,
    PoseWatch,
    SecureStack,
    counting_queryable,
    drive_for,
    moved,
    start_navigation_stack,
    tree,
)


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[SecureStack]:
    root = tmp_path_factory.mktemp("secure-stack")
    secure = SecureStack(root)
    try:
        start_navigation_stack(secure, rate=5, alive_within_s=60, schema_args={
            "navigation": ("--param", f"trace_dir={root / 'traces'}")})
        yield secure
    finally:
        secure.close()


def test_unauthenticated_and_wrong_password_are_refused(stack: SecureStack):
    endpoint = stack.endpoint
    assert stack.try_open(ZenohSettings(router=endpoint)) is None
    assert stack.try_open(ZenohSettings(router=endpoint, user="operator",
                                        password="guess")) is None
    assert stack.try_open(ZenohSettings(router=endpoint, user="intruder",
                                        password="intruder")) is None
    assert stack.try_open(stack.settings("observer")) is not None  # the right password works


def test_only_the_runtime_moves_the_robot(stack: SecureStack):
    watch = PoseWatch(stack.session("observer"), stack.keys)
    evaluator = stack.session("evaluator")
    assert stack.reset(evaluator, START)[0].ok
    before = watch.after(watch.now().stamp)
    for role in ("observer", "operator", "vff"):
        attacker = stack.session(role)
        assert drive_for(attacker, stack.keys.motors, 1.0) > 10
        # The gate's input: commands "from vff" that the runtime would forward if ACTIVE.
        drive_for(attacker, stack.keys.schema_motors("vff"), 0.5)
    after = watch.after(before.stamp + 2.0)
    assert moved(before, after) < 0.01, f"the robot moved {moved(before, after):.3f} m"

    # Control: the same commands with the runtime's credentials do drive it.
    drive_for(stack.session("runtime"), stack.keys.motors, 1.0)
    driven = watch.after(after.stamp + 1.0)
    assert moved(after, driven) > 0.3


def test_operator_cannot_reset_the_simulator(stack: SecureStack):
    watch = PoseWatch(stack.session("observer"), stack.keys)
    evaluator = stack.session("evaluator")
    assert stack.reset(evaluator, START)[0].ok
    before = watch.after(watch.now().stamp)
    assert stack.reset(stack.session("operator"), (8.0, 4.0, 0.0)) == []  # no reply at all
    for role in ("observer", "navigation"):
        assert stack.reset(stack.session(role), (8.0, 4.0, 0.0)) == []
    after = watch.after(before.stamp + 1.0)
    assert moved(before, after) < 0.01
    assert stack.reset(evaluator, (2.5, 1.5, 0.0))[0].ok  # the reserved role can
    # Poses of the old run, published just before the reset, may still be on their way.
    wait_until(lambda: abs(watch.now().x - 2.5) < 0.05, 10.0,
               what="the robot at x 2.5 after the evaluator's reset")


def test_operator_cannot_speak_for_navigation(stack: SecureStack):
    states: list[StateChange] = []
    observer = stack.session("observer")
    observer.declare_subscriber(stack.keys.any_state,
                                lambda s: states.append(StateChange.decode(s.payload.to_bytes())))
    operator = stack.session("operator")
    keys = stack.keys
    forged = ActivationRequest(requester="navigation", target="vff", action="wake",
                               params={"goal_id": 7}).encode()
    operator.put(keys.runtime_request, forged)  # the runtime checks who the key speaks for
    operator.put(keys.schema_request("navigation"), forged)  # the ACL drops it
    attempts = [("vff", "wake", {}),  # not a root: only Navigation wakes VFF
                ("vff", "modulate", {"security_front": 0.0}),
                ("navigation", "wake", {"goal_x": 1e9, "goal_y": 4.0, "goal_id": 8}),
                ("navigation", "modulate", {"proximity_threshold": 50.0})]
    for target, action, params in attempts:
        operator.put(keys.runtime_request, ActivationRequest(
            requester=OPERATOR, target=target, action=action, params=params).encode())
    # The runtime handles the requests in order: the last one's refusal comes last. (Counting
    # "refused " raced: the stack is the module's, and an earlier test's lines count too.)
    log = wait_until(lambda: "proximity_threshold is not" in (text := stack.log("runtime"))
                     and text, 10, interval=0.1, what="the runtime's refusals in its log")
    assert "requester 'navigation' on the key of 'the operator'" in log
    assert "vff is not a root schema" in log
    assert "goal_x=1000000000.0 is outside" in log
    assert "proximity_threshold is not a modulation parameter" in log
    assert [c for c in states if c.state != "SLEPT"] == []  # nobody woke


def test_impostor_schema_is_refused_and_logged(stack: SecureStack):
    observer, lane = stack.session("observer"), stack.lane("observer")
    owner = next(s for s in tree(observer, lane).schemas if s.name == "navigation")
    impostor = stack.start("impostor", "jde_runtime.transport.schema_cli", "navigation", "--clock",
                           "sim",
                           role="navigation")
    assert impostor.wait(60) == 3  # told by the runtime to exit
    assert "refused by the runtime" in stack.log("impostor")
    runtime_log = stack.log("runtime")
    assert "IMPOSTOR refused: a second process under the live schema name navigation" \
        in runtime_log
    assert f"owned by pid {owner.pid}" in runtime_log
    still = next(s for s in tree(observer, lane).schemas if s.name == "navigation")
    assert still.alive and still.pid == owner.pid and still.zid == owner.zid


def test_operator_reaches_a_goal_despite_rogue_maps(stack: SecureStack):
    evaluator = stack.session("evaluator")
    assert stack.reset(evaluator, START)[0].ok
    # Two other processes holding the simulator's credentials answer the map query with a map
    # that is all walls, one at once and one late: under "first reply" or "latest reply wins"
    # the goal would be inside an obstacle.
    keys = stack.keys
    walls = OccupancyGrid(name="rogue", version=1, resolution=0.05, width=200, height=160,
                          cells=np.ones((160, 200), np.uint8).tobytes()).encode()

    def late(query: zenoh.Query) -> None:
        timer = threading.Timer(0.15, lambda: (query.reply(keys.map, walls), query.drop()))
        timer.start()

    heard = counting_queryable(stack.session("sim"), keys.map, late)
    heard_early = counting_queryable(stack.session("sim"), keys.map,
                                     lambda query: query.reply(keys.map, walls))
    result = stack.ctl_goal()
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert "arrived" in result.stdout
    assert len(heard) >= 2 and len(heard_early) >= 2  # Navigation and Build-Gradient asked


def test_map_replies_count_only_from_the_simulator(stack: SecureStack):
    """Whichever comes first, a schema keeps the reply of the session the runtime names."""
    keys = stack.keys
    rogue = OccupancyGrid(name="rogue", version=1, resolution=0.05, width=2, height=2,
                          cells=bytes(4)).encode()
    heard = counting_queryable(stack.session("sim"), keys.map,
                               lambda query: query.reply(keys.map, rogue))
    schema = stack.session("navigation")
    gate = ReplyGate(schema, keys, logging.getLogger("test.gate"))
    replies = [r for r in schema.get(keys.map, timeout=3.0,
                                     consolidation=zenoh.ConsolidationMode.NONE)
               if r.ok is not None]
    assert len(replies) >= 2 and heard  # (earlier tests' rogues may still be answering)
    kept = [OccupancyGrid.decode(r.ok.payload.to_bytes()) for r in replies
            if gate.accept(keys.map, r)]
    assert len(kept) == 1 and kept[0].name == "small"
    assert gate.rejected == len(replies) - 1
    owners = {owner.key: owner for owner in tree(schema, stack.lane("navigation")).owners}
    assert owners[keys.map].name == "sim"


def test_jde_ctl_goal_checks_the_map_of_the_simulator_only(stack: SecureStack):
    """Rogue repliers with the simulator's password answer every map query, at once and late,
    with a 2×2 map; jde-ctl goal keeps the reply of the session the runtime names (main: whichever
    came first, and the goal was refused as outside the map 'rogue')."""
    keys = stack.keys
    rogue = OccupancyGrid(name="rogue", version=1, resolution=0.05, width=2, height=2,
                          cells=bytes(4)).encode()
    def late(query: zenoh.Query) -> None:  # kept by a default (latest reply) consolidation
        threading.Timer(0.2, lambda: (query.reply(keys.map, rogue), query.drop())).start()

    heard = counting_queryable(stack.session("sim"), keys.map,
                               lambda query: query.reply(keys.map, rogue))
    counting_queryable(stack.session("sim"), keys.map, late)
    outcomes = []
    for _ in range(6):
        result = stack.ctl("goal", str(GOAL[0]), str(GOAL[1]), timeout=60)
        outcomes.append((result.returncode, result.stdout[-300:] + result.stderr[-300:]))
    stack.ctl("cancel", timeout=60)
    assert len(heard) >= 6  # the rogue was asked every time
    assert all(code == 0 and "rogue" not in text for code, text in outcomes), outcomes


def test_the_viewer_shows_the_map_of_the_simulator_only(stack: SecureStack):
    """The live view asks the map as the operator; rogue repliers with the simulator's
    password answer at once and late (main: the late rogue's map was shown)."""
    from viewer.web import Viewer  # the web server's module, only for this test

    keys = stack.keys
    rogue = OccupancyGrid(name="rogue", version=1, resolution=0.05, width=2, height=2,
                          cells=bytes(4)).encode()

    def late(query: zenoh.Query) -> None:
        threading.Timer(0.2, lambda: (query.reply(keys.map, rogue), query.drop())).start()

    heard = counting_queryable(stack.session("sim"), keys.map,
                               lambda query: query.reply(keys.map, rogue))
    counting_queryable(stack.session("sim"), keys.map, late)
    stop = threading.Event()
    viewer = Viewer(stack.settings("operator"), stop)
    source = threading.Thread(target=viewer.run_source, daemon=True)
    source.start()
    try:
        grid = wait_until(lambda: viewer.state.grid, 30, interval=0.1,
                          what="the viewer's map")
        assert heard and grid.name == "small", grid.name
    finally:
        stop.set()
        source.join(10)
