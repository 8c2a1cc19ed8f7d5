"""``jde view``: the live web page of one robot, fed over a WebSocket from Zenoh.

One process: a Zenoh client session (subscriptions store the latest samples, a polling thread
asks the runtime for its tree and the simulator for its map), and an asyncio HTTP +
WebSocket server (the ``websockets`` library) that serves the page from ``viewer/static``
(plain HTML/JS, nothing from the network) and pushes a frame to each page ``--fps`` times
per wall second, built from the latest state: whatever the sim rate, drawing is throttled,
receiving is not. The page sends goals (a click on the map) and cancel requests back.
With ``--foxglove`` the same state also goes to Foxglove through foxglove-sdk's WebSocket
server (see the README, "Watching the robot" → "Foxglove").

Exit status: 0 stopped by Ctrl-C / SIGTERM, 1 the server could not start, 2 bad arguments.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import logging
import sys
import threading
import time
from collections.abc import Callable
from http import HTTPStatus
from pathlib import Path
from typing import Any

import websockets
import zenoh
from websockets.asyncio.server import ServerConnection, serve
from websockets.datastructures import Headers
from websockets.http11 import Request, Response

from jde_runtime.security.exposure import check_listen_host
from jde_runtime.security.identity import ReplyGate
from jde_runtime.transport.zenoh_session import (
    ZenohSettings,
    add_zenoh_arguments,
)
from jde_runtime.wire.codec import MalformedMessage
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import TreeReply
from operator_tools import client
from operator_tools.command_line import (
    VIEW_PORT,
    OneLineParser,
    add_foxglove_arguments,
    port_number,
    positive,
)
from operator_tools.goal_follower import new_goal, put_goal
from robot_interface.messages import OccupancyGrid
from schemas.navigation_messages import GradientField
from viewer import render
from viewer.source import Poller, Source, query_raw
from viewer.state import LiveState, start_live
from viewer.topics import live_keys

log = logging.getLogger("jde.view")
STATIC = Path(__file__).resolve().parent / "static"
FILES = {"/": ("index.html", "text/html; charset=utf-8"),
         "/index.html": ("index.html", "text/html; charset=utf-8"),
         "/view.js": ("view.js", "text/javascript; charset=utf-8"),
         "/view.css": ("view.css", "text/css; charset=utf-8")}
WS_PATH = "/ws"
TREE_PERIOD_S = 1.0  # s wall between tree queries
MAP_PERIOD_S = 1.0  # s wall between map queries while the map is wanted
GRADIENT_PERIOD_S = 2.0  # s wall between field queries while one is missing
EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="jde view",
        description="Serve a live web page of the robot (map, distance field, route, laser, "
                    "robot and its trail coloured by the schema in control, security "
                    "rectangle, movers, intruder, schema tree, navigation status, sim "
                    "clock). Click the map to send a goal; the Cancel button stops it. "
                    "Open the printed URL in a browser; nothing is loaded from the network.",
        epilog="example: jde view --port 8080, then open http://127.0.0.1:8080/")
    add_zenoh_arguments(parser)
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to serve the page on (default %(default)s; 0.0.0.0 "
                             "for every interface, with --insecure: the page has no login)")
    parser.add_argument("--port", type=port_number, default=VIEW_PORT,
                        help="HTTP/WebSocket port (default %(default)s; 0 = any free port)")
    parser.add_argument("--fps", type=positive, default=10.0,
                        help="frames per wall second pushed to each page (default "
                             "%(default)s)")
    add_foxglove_arguments(parser)
    parser.add_argument("--params", metavar="FILE",
                        help="parameter YAML keyed by node (robot and intruder radius)")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    return parser


class Viewer:
    """The live state of one robot plus the Zenoh source that feeds it."""

    def __init__(self, settings: ZenohSettings, stop: threading.Event) -> None:
        self.settings = settings
        self.keys = Keys(settings.robot, settings.user)  # (its role: its lane of the tree)
        self.state = LiveState(self.keys)
        self.stop = stop
        self.source = Source(settings, live_keys(self.keys), self.state.feed,
                             self.state.set_alive, stop)
        self._asked_gradient = False
        self._gate: ReplyGate | None = None  # the map and the field: their owner's replies
        self.source.pollers += [Poller(TREE_PERIOD_S, self._poll_tree),
                                Poller(MAP_PERIOD_S, self._poll_map),
                                Poller(GRADIENT_PERIOD_S, self._poll_gradient)]

    def _poll_tree(self, session: zenoh.Session) -> None:
        self.state.set_tree(_decoded(TreeReply, query_raw(session, self.keys.tree,
                                                          timeout=1.0)))

    def _owned(self, session: zenoh.Session, key: str) -> Callable[[zenoh.Reply], bool]:
        """Accepts only the reply of the session the runtime names as ``key``'s owner (a rogue
        with the simulator's password answered the map too)."""
        if self._gate is None:
            self._gate = ReplyGate(session, self.keys, log)
        gate = self._gate
        return lambda reply: gate.accept(key, reply)

    def _poll_map(self, session: zenoh.Session) -> None:
        if self.state.map_wanted:
            self.state.set_grid(_decoded(OccupancyGrid, query_raw(
                session, self.keys.map, accept=self._owned(session, self.keys.map))))

    def _poll_gradient(self, session: zenoh.Session) -> None:
        # Once at start (a field built before the view), then while one is missing.
        if not self._asked_gradient or self.state.wants_gradient():
            self._asked_gradient = True
            key = self.keys.stimulus("gradient")
            gradient = _decoded(GradientField, query_raw(
                session, key, timeout=2.0, accept=self._owned(session, key)))
            status = self.state.status
            if gradient is not None and (status is None or status.goal_id == gradient.goal_id):
                self.state.set_gradient(gradient)

    def run_source(self) -> None:
        """Open the session (waiting for the router) and poll until stopped."""
        try:
            self.source.open()
        except ConnectionError:
            return
        log.info("connected to %s, robot %r", self.settings.router, self.keys.robot)
        try:
            self.source.poll()
        finally:
            self.source.close()

    # --- operator actions from the page --------------------------------------------------
    def goal(self, x: Any, y: Any) -> dict[str, Any]:
        session = self.source.session
        if session is None:
            return {"type": "error", "message": "not connected to the stack yet"}
        try:
            x, y = float(x), float(y)
            client.check_goal(x, y, self.state.grid)
        except (TypeError, ValueError) as error:
            return {"type": "error", "message": str(error)}
        tree = self.state.tree
        if tree is not None and not any(info.name == client.NAVIGATION and info.alive
                                        for info in tree.schemas):
            return {"type": "error", "message": "the navigation schema is not running"}
        goal = new_goal(x, y)
        put_goal(session, self.keys, goal)
        log.info("goal %s sent from the page: (%.2f, %.2f)", goal.name, x, y)
        return {"type": "goal_sent", "goal_id": goal.goal_id, "goal": goal.name, "x": x, "y": y}

    def cancel(self) -> dict[str, Any]:
        session = self.source.session
        if session is None:
            return {"type": "error", "message": "not connected to the stack yet"}
        client.cancel(session, self.keys)
        return {"type": "info", "message": "cancel sent: navigation goes to sleep"}


def _decoded(message_type: type, raw: bytes | None) -> Any:
    if raw is None:
        return None
    with contextlib.suppress(MalformedMessage):
        return message_type.decode(raw)
    return None


class PageServer:
    """HTTP for the static page, WebSocket ``/ws`` for the live frames."""

    def __init__(self, viewer: Viewer, fps: float, radii: tuple[float, float]) -> None:
        self.viewer = viewer
        self.period = 1.0 / fps
        self.radii = radii
        self.clients = 0
        self._snapshot: tuple[float, Any] = (0.0, None)

    def http(self, connection: ServerConnection, request: Request) -> Response | None:
        path = request.path.split("?", 1)[0]
        if path == WS_PATH:
            return None  # on to the WebSocket handshake
        entry = FILES.get(path)
        if entry is None:
            return connection.respond(HTTPStatus.NOT_FOUND, f"no such page: {path}\n")
        name, content_type = entry
        body = (STATIC / name).read_bytes()
        headers = Headers([("Content-Type", content_type), ("Content-Length", str(len(body))),
                           ("Cache-Control", "no-cache")])
        return Response(HTTPStatus.OK.value, "OK", headers, body)

    def snapshot(self) -> Any:
        """One snapshot per frame period, shared by every page."""
        made, snap = self._snapshot
        now = time.monotonic()
        if snap is None or now - made >= self.period * 0.5:
            snap = self.viewer.state.snapshot()
            self._snapshot = (now, snap)
        return snap

    async def handle(self, ws: ServerConnection) -> None:
        self.clients += 1
        viewer = self.viewer
        try:
            await ws.send(json.dumps({"type": "hello", "robot": viewer.keys.robot,
                                      "router": viewer.settings.router,
                                      "colours": render.COLOURS, "fps": 1.0 / self.period}))
            sender = asyncio.create_task(self._push(ws))
            try:
                async for text in ws:
                    reply = self._on_message(text)
                    if reply is not None:
                        await ws.send(json.dumps(reply))
            finally:
                sender.cancel()
                with contextlib.suppress(asyncio.CancelledError, websockets.ConnectionClosed):
                    await sender
        except websockets.ConnectionClosed:
            pass
        finally:
            self.clients -= 1

    def _on_message(self, text: str | bytes) -> dict[str, Any] | None:
        try:
            message = json.loads(text)
            kind = message.get("type")
        except (ValueError, AttributeError):
            return {"type": "error", "message": "not a JSON object"}
        if kind == "goal":
            return self.viewer.goal(message.get("x"), message.get("y"))
        if kind == "cancel":
            return self.viewer.cancel()
        return {"type": "error", "message": f"unknown request {kind!r}"}

    async def _push(self, ws: ServerConnection) -> None:
        state = self.viewer.state
        map_serial = field_serial = -1
        trail_epoch, trail_index = -1, 0
        while True:
            began = time.monotonic()
            if state.map_serial != map_serial and state.grid is not None:
                map_serial = state.map_serial
                await ws.send(json.dumps(render.map_message(state.grid, map_serial)))
                field_serial = -1  # the field is drawn over this map: send it again
            if state.field_serial != field_serial:
                field_serial = state.field_serial
                await ws.send(json.dumps(render.field_message(state.gradient, state.grid,
                                                              field_serial)))
            trail = state.trail_since(trail_epoch, trail_index)
            trail_epoch, trail_index = trail[0], trail[1] + len(trail[2])
            frame = render.frame_message(self.snapshot(), trail, self.radii)
            frame["map_serial"], frame["field_serial"] = map_serial, field_serial
            try:
                text = json.dumps(frame, allow_nan=False)  # JSON.parse refuses NaN
            except ValueError as error:
                log.warning("frame not sent: %s", error)
            else:
                await ws.send(text)
            await asyncio.sleep(max(0.0, self.period - (time.monotonic() - began)))


async def serve_page(server: PageServer, host: str, port: int, stop: threading.Event,
                     on_ready: Any = None) -> None:
    async with serve(server.handle, host, port, process_request=server.http,
                     compression=None, max_size=2 ** 20) as ws_server:
        bound = ws_server.sockets[0].getsockname()[1] if ws_server.sockets else port
        if on_ready is not None:
            on_ready(bound)
        while not stop.is_set():
            await asyncio.sleep(0.2)


def url_for(host: str, port: int) -> str:
    shown = "127.0.0.1" if host in ("0.0.0.0", "") else host
    shown = f"[{shown}]" if ":" in shown else shown
    return f"http://{shown}:{port}/"


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    started = start_live("jde view", args, lambda args: check_listen_host(args.host,
                                                                          args.insecure))
    if started is None:
        return EXIT_USAGE
    sizes, settings, stop = started
    viewer = Viewer(settings, stop)
    bridge = None
    if args.foxglove:
        from viewer.foxglove_live import FoxgloveLive  # foxglove-sdk only when asked for
        try:
            bridge = FoxgloveLive(viewer.state, args.host, args.foxglove_port, stop, sizes)
        except RuntimeError as error:
            print(f"jde view: error: cannot start the Foxglove server: {error}",
                  file=sys.stderr)
            return EXIT_FAILED
        print(f"jde view: Foxglove: in Foxglove, Open connection → Foxglove WebSocket → "
              f"{url_for(args.host, bridge.port).replace('http', 'ws', 1).rstrip('/')}",
              flush=True)
    source = threading.Thread(target=viewer.run_source, name="jde-view-zenoh", daemon=True)
    source.start()
    if bridge is not None:
        bridge.start()

    def ready(port: int) -> None:
        print(f"jde view: serving {url_for(args.host, port)} (robot {viewer.keys.robot!r}, "
              f"router {viewer.settings.router})", flush=True)

    code = EXIT_OK
    try:
        asyncio.run(serve_page(PageServer(viewer, args.fps, sizes), args.host, args.port,
                               stop, ready))
    except OSError as error:
        print(f"jde view: error: cannot serve on {args.host}:{args.port}: {error.strerror}",
              file=sys.stderr)
        code = EXIT_FAILED
    except KeyboardInterrupt:
        pass
    finally:
        stop.set()
        if bridge is not None:
            bridge.close()
        source.join(timeout=5.0)
    return code


if __name__ == "__main__":
    sys.exit(main())

