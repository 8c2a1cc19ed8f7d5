"""``jde view --foxglove``: the live state served to Foxglove by foxglove-sdk's WebSocket
server (protocol ``foxglove.sdk.v1`` / ``foxglove.websocket.v1``), at a bounded rate like the
page: the latest scan, pose, obstacles and statuses ``RATE_HZ`` times per wall second, the
map and the field when they change, the trail as it grows."""

from __future__ import annotations

import logging
import threading
import time

import foxglove
from foxglove import Context

from viewer.foxglove_out import FoxgloveOut
from viewer.state import LiveState

log = logging.getLogger("jde.view")
RATE_HZ = 20.0  # wall: scans, poses, obstacles, statuses pushed per second
SCHEMAS_PERIOD_S = 0.5  # wall


class Resend:
    """foxglove-sdk server listener: a client subscribing to a topic that is only logged when
    it changes (map, field, route, trail, robot shape) gets it again."""

    def __init__(self) -> None:
        self.topics: set[str] = set()

    def on_subscribe(self, client: object, channel: object) -> None:
        self.topics.add(getattr(channel, "topic", ""))

    def take(self) -> set[str]:
        topics, self.topics = self.topics, set()
        return topics


class FoxgloveLive(threading.Thread):
    """Starts the server at once (RuntimeError when it cannot); :meth:`start` runs the
    publishing loop until ``stop``."""

    def __init__(self, state: LiveState, host: str, port: int, stop: threading.Event,
                 radii: tuple[float, float] = (0.25, 0.25)) -> None:
        super().__init__(name="jde-view-foxglove", daemon=True)
        self.state = state
        self.stop = stop
        self.radii = radii
        self.context = Context()
        self.out = FoxgloveOut(self.context)
        self.resend = Resend()
        try:
            self.server = foxglove.start_server(name=f"jde-nav {state.keys.robot}", host=host,
                                                port=port, context=self.context,
                                                server_listener=self.resend)
        except Exception as error:  # foxglove-sdk raises its own error types
            raise RuntimeError(str(error)) from None
        self.port = self.server.port

    def run(self) -> None:
        state, out = self.state, self.out
        map_serial = field_serial = -1
        epoch, index = -1, 0
        last_scan = last_pose = None
        next_schemas = 0.0
        while not self.stop.wait(1.0 / RATE_HZ):
            try:
                wall = time.time()
                again = self.resend.take()
                if "/map" in again:
                    map_serial = -1
                if again & {"/field", "/route"}:
                    field_serial = -1
                if "/trail" in again:
                    epoch, index = -1, 0
                if "/robot_shape" in again:
                    out.forget_shape()
                if state.map_serial != map_serial and state.grid is not None:
                    map_serial = state.map_serial
                    out.occupancy(state.grid, wall)
                if state.field_serial != field_serial:
                    field_serial = state.field_serial
                    if state.gradient is not None:
                        out.field(state.gradient, wall)
                snap = state.snapshot()
                if snap.scan is not None and snap.scan is not last_scan:
                    out.scan(snap.scan, wall)
                    last_scan = snap.scan
                if snap.pose is not None and snap.pose is not last_pose:
                    out.pose(snap.pose, wall)
                    last_pose = snap.pose
                epoch, start, points, owners = state.trail_since(epoch, index)
                index = start + len(points)
                out.trail(epoch, start, points, owners, wall)
                radius, footprint = snap.body or (self.radii[0], [])
                out.robot_shape(radius, snap.security,
                                snap.pose.controller if snap.pose else "", wall, footprint)
                out.obstacles(snap.movers, snap.intruder, self.radii[1], wall)
                if snap.status is not None:
                    out.navigation(snap.status, wall)
                if snap.clock is not None:
                    out.sim(snap.clock, snap.stats, wall)
                if wall >= next_schemas:
                    next_schemas = wall + SCHEMAS_PERIOD_S
                    out.schemas(snap.tree, snap.motor_owner,
                                snap.clock.stamp if snap.clock else None, wall)
            except (ValueError, TypeError) as error:  # a message foxglove-sdk refused
                log.warning("foxglove: %s", error)

    def close(self) -> None:
        self.stop.set()
        if self.is_alive():
            self.join(timeout=2.0)
        self.server.stop()
