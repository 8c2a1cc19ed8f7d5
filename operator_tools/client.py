"""The operator's side of the stack over Zenoh, shared by jde-ctl, ``jde up`` and jde-eval:
find the runtime, send and cancel goals, read the map, the tree and the last run's trace,
and draw the trace as the paper's Fig. 5."""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from collections.abc import Callable
from os import PathLike
from typing import TypeVar

import numpy as np
import zenoh

from jde_runtime.core.states import SchemaState
from jde_runtime.plumbing.files import atomic_path
from jde_runtime.security.identity import ReplyGate
from jde_runtime.transport.query import first_valid_reply
from jde_runtime.transport.zenoh_session import ZenohSettings, open_session
from jde_runtime.wire.codec import MalformedMessage, Message, ParamValue
from jde_runtime.wire.keys import OPERATOR, Keys
from jde_runtime.wire.runtime_messages import ActivationRequest, SchemaInfo, TreeReply
from maps import OccupancyMap
from navigation.figure import render_run_png
from robot_interface.messages import OccupancyGrid
from schemas.navigation_messages import NAVIGATION_SCHEMA, NavigationStatus, RunTrace
from simulator.sim_messages import SimReply, SimReset, SimResume

NAVIGATION = NAVIGATION_SCHEMA
CONNECT_WAIT_S = 3.0  # s, wall: how long a tool waits for the router
TRACE_POLL_S = 0.3  # s, wall between two trace queries while the run settles
M = TypeVar("M", bound=Message)
log = logging.getLogger("jde.client")


class StackError(RuntimeError):
    """The stack is not there or did not answer: a one-line message for the user."""


def connect(settings: ZenohSettings, wait_s: float = CONNECT_WAIT_S) -> zenoh.Session:
    """A client session to the router, or StackError after ``wait_s`` seconds."""
    try:
        return open_session(settings, wait_s=wait_s)
    except ConnectionError:
        raise StackError(f"no router at {settings.router}: is `jde up` running?") from None


def query_one(session: zenoh.Session, key: str, message_type: type[M],
              payload: Message | None = None, timeout: float = 2.0) -> M | None:
    """The first valid reply to a query on ``key``, or None."""
    return first_valid_reply(session, key, message_type, payload, timeout)


def subscribe(session: zenoh.Session, key: str, message_type: type[M],
              on_message: Callable[[M], None]) -> zenoh.Subscriber:
    """A subscriber that hands every valid ``message_type`` on ``key`` to ``on_message``
    (on a Zenoh thread: keep it short) and ignores malformed samples."""
    return session.declare_subscriber(key, decoder(message_type, on_message))


def decoder(message_type: type[M],
            on_message: Callable[[M], None]) -> Callable[[zenoh.Sample], None]:
    """A sample callback handing every valid ``message_type`` to ``on_message``."""
    def receive(sample: zenoh.Sample) -> None:
        with contextlib.suppress(MalformedMessage):
            on_message(message_type.decode(sample.payload.to_bytes()))
    return receive


def subscribe_status(session: zenoh.Session, keys: Keys,
                     on_status: Callable[[NavigationStatus], None]) -> zenoh.Subscriber:
    """Navigation's status stream."""
    return subscribe(session, keys.schema_status(NAVIGATION), NavigationStatus, on_status)


def tree(session: zenoh.Session, keys: Keys, router: str, timeout: float = 2.0) -> TreeReply:
    """The runtime's schema tree; StackError when no runtime answers."""
    reply = query_one(session, keys.tree, TreeReply, timeout=timeout)
    if reply is None:
        raise StackError(f"no runtime at {router} for robot {keys.robot!r}: "
                         f"is `jde up` running?")
    return reply


def schema_condition(info: SchemaInfo) -> str:
    """A schema's state as an operator reads it: DEAD, STALE, or its state."""
    if not info.alive:
        return "DEAD"
    return f"{info.state} STALE" if info.stale else info.state


def navigation_info(session: zenoh.Session, keys: Keys, router: str) -> SchemaInfo:
    """What the runtime knows of Navigation; StackError unless it is known and alive."""
    schemas = {info.name: info for info in tree(session, keys, router).schemas}
    info = schemas.get(NAVIGATION)
    if info is None:
        raise StackError("the navigation schema is not running (not known to the runtime)")
    if not info.alive:
        raise StackError("the navigation schema is dead (its process is gone)")
    return info


def navigation_state(session: zenoh.Session, keys: Keys, router: str) -> SchemaState:
    """Navigation's state; StackError unless it is known and alive."""
    return SchemaState(navigation_info(session, keys, router).state)


def require_navigation(session: zenoh.Session, keys: Keys, router: str) -> None:
    """StackError unless the runtime knows a live Navigation schema."""
    navigation_info(session, keys, router)


def grid(session: zenoh.Session, keys: Keys, timeout: float = 3.0) -> OccupancyGrid | None:
    """The simulator's current map, or None when nobody serves it: only the reply of the
    session the runtime names as the map's owner counts (a rogue replier with the simulator's
    password answered first one goal in five)."""
    gate = ReplyGate(session, keys, log)
    return first_valid_reply(session, keys.map, OccupancyGrid, timeout=timeout,
                             accept=lambda reply: gate.accept(keys.map, reply))


def check_goal(x: float, y: float, occupancy: OccupancyGrid | None) -> None:
    """ValueError for a goal that is not finite or (when the map is known) outside it."""
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"goal ({x}, {y}) is not a pair of finite numbers")
    if occupancy is None:
        return
    x0, y0 = occupancy.origin_x, occupancy.origin_y
    x1 = x0 + occupancy.width * occupancy.resolution
    y1 = y0 + occupancy.height * occupancy.resolution
    if not (x0 <= x < x1 and y0 <= y < y1):
        raise ValueError(f"goal ({x:g}, {y:g}) is outside the map {occupancy.name!r} "
                         f"(x in [{x0:g}, {x1:g}), y in [{y0:g}, {y1:g}))")


def wake_navigation(session: zenoh.Session, keys: Keys, x: float, y: float, goal_id: int,
                    **params: ParamValue) -> None:
    """Wake (or modulate) Navigation with a destination (and any other of its parameters,
    e.g. ``goal_timeout_s``), as the operator: the wake of a goal, whose protocol
    (``operator_tools.goal_follower``) names it first."""
    params.update(goal_x=float(x), goal_y=float(y), goal_id=int(goal_id))
    session.put(keys.runtime_request, ActivationRequest(
        requester=OPERATOR, target=NAVIGATION, action="wake", params=params).encode())


def cancel(session: zenoh.Session, keys: Keys) -> None:
    """Put Navigation (and with it its children) to sleep."""
    session.put(keys.runtime_request, ActivationRequest(
        requester=OPERATOR, target=NAVIGATION, action="sleep").encode())


def reset_sim(session: zenoh.Session, keys: Keys, request: SimReset,
              timeout: float = 10.0) -> SimReply:
    """Reset the simulator; StackError when it does not answer."""
    reply = query_one(session, keys.sim_control, SimReply, payload=request, timeout=timeout)
    if reply is None:
        raise StackError("the simulator did not answer the reset (a secure stack answers "
                         "only the evaluator role: see `jde secrets`)")
    return reply


def resume_sim(session: zenoh.Session, keys: Keys, run: int, timeout: float = 10.0) -> SimReply:
    """End the pause of a ``SimReset(paused=True)`` of run ``run``; StackError when the
    simulator does not answer."""
    reply = query_one(session, keys.sim_resume, SimReply, payload=SimResume(run=run),
                      timeout=timeout)
    if reply is None:
        raise StackError("the simulator did not answer the resume")
    return reply


def last_trace(session: zenoh.Session, keys: Keys, timeout: float = 5.0) -> RunTrace | None:
    return query_one(session, keys.schema_trace(NAVIGATION), RunTrace, timeout=timeout)


def wait_trace(session: zenoh.Session, keys: Keys, goal_id: int, timeout: float,
               stop: threading.Event | None = None) -> RunTrace | None:
    """Navigation's trace of ``goal_id`` once it serves it (it settles the run first), or
    None after ``timeout`` wall seconds (or when ``stop`` is set)."""
    stop = stop or threading.Event()
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not stop.is_set():
        trace = last_trace(session, keys, timeout=min(2.0, timeout))
        if trace is not None and trace.goal_id == goal_id:
            return trace
        stop.wait(TRACE_POLL_S)
    return None


def draw_trace(trace: RunTrace, path: str | PathLike[str],
               occupancy: OccupancyGrid | None = None) -> tuple[int, int]:
    """Write the Fig. 5 figure of ``trace`` (field, route, who drove where) to ``path``.

    ValueError when the trace holds no gradient field to draw on."""
    gradient = trace.gradient
    if gradient is None or gradient.width == 0 or not gradient.field:
        raise ValueError("the last run has no gradient field to draw (no plan was built)")
    samples = trace.samples_array()
    names = list(trace.controllers)
    owners = [names[int(i)] if 0 <= int(i) < len(names) else "" for i in samples[:, 4]]
    blocked = None
    if occupancy is not None and (occupancy.height, occupancy.width) == (gradient.height,
                                                                         gradient.width):
        blocked = OccupancyMap.from_message(occupancy).solid
    route = gradient.route_array() if gradient.route else None
    with atomic_path(path) as temporary:  # never half a figure, even on Ctrl-C
        return render_run_png(temporary, gradient.field_array(), gradient.resolution,
                              (gradient.origin_x, gradient.origin_y), route,
                              points_xy=np.asarray(samples[:, 1:3], np.float64),
                              point_owner=owners, goal=(gradient.goal_x, gradient.goal_y),
                              blocked=blocked)


def sim_alive(session: zenoh.Session, keys: Keys, timeout: float = 1.0) -> bool:
    """True when the simulator holds its liveliness token."""
    return any(reply.ok is not None
               for reply in session.liveliness().get(keys.sim_alive, timeout=timeout))


def missing(session: zenoh.Session, keys: Keys, schemas: tuple[str, ...] | list[str],
            need_sim: bool = True) -> list[str]:
    """Parts of the stack not up yet: "runtime", "sim" and the schemas the runtime does not
    know alive (an empty list = the stack is complete)."""
    reply = query_one(session, keys.tree, TreeReply, timeout=1.0)
    if reply is None:
        absent = ["runtime", *schemas]
    else:
        alive = {info.name for info in reply.schemas if info.alive}
        absent = [name for name in schemas if name not in alive]
    if need_sim and not sim_alive(session, keys):
        absent.insert(0, "sim")
    return absent
