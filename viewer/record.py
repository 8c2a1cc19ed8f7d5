"""``jde record``: every message of one robot, raw, into an MCAP file that Foxglove opens.

A :class:`Recorder` subscribes to ``jde/<robot>/**`` and to the liveliness of the robot's
processes, and writes each sample as it came (topic = key, msgpack: an exact replay) plus
Foxglove's channels converted from them (:mod:`viewer.foxglove_out`). What only exists as a
queryable is asked for and written as ``KEY#reply``: the runtime's tree every second, the map
at start and after every simulator reset, the gradient stimulus at start, and Navigation's
trace at start, after every run and at the end (see :mod:`viewer.topics`). A writer thread
does the writing (callbacks only queue) and closes the current chunk every second, so a
recorder that crashes leaves a file readable up to the last second or so.

Exit status: 0 done (Ctrl-C, SIGTERM or --duration), 1 the recording failed, 2 bad arguments.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import queue
import sys
import threading
import time
from pathlib import Path
from typing import Any

import foxglove
import msgpack
import zenoh
from foxglove import Channel, Context, Schema

from jde_runtime.transport.zenoh_session import (
    ZenohSettings,
    add_zenoh_arguments,
)
from jde_runtime.wire import runtime_messages as protocol
from jde_runtime.wire.codec import MalformedMessage
from jde_runtime.wire.keys import Keys
from operator_tools.command_line import OneLineParser, positive
from robot_interface import messages as robot_messages
from schemas.navigation_messages import (
    GradientField,
    NavigationPhase,
    NavigationStatus,
    RunTrace,
)
from simulator.sim_messages import MoverStates, SimStats
from viewer.foxglove_out import FoxgloveOut
from viewer.recording import ALIVE_KIND, INFO, REPLY_KIND, SAMPLE
from viewer.source import Poller, Source, query_raw
from viewer.state import Trail, described_body, schema_rows, security_rectangle, start_live
from viewer.topics import ALIVE, NAVIGATION, RAW_ENCODING, REPLY, message_type

log = logging.getLogger("jde.record")
FLUSH_S = 1.0  # s wall: the current chunk is closed (written for good) this often
TREE_PERIOD_S = 1.0  # s wall between tree queries
TRACE_WAIT_S = 30.0  # s wall: how long a finished run's trace is waited for
THROTTLED_S = 0.1  # s wall between /obstacles and /sim messages
EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class Writer(threading.Thread):
    """Owns the MCAP file: raw channels made on first use, Foxglove channels, flushing."""

    def __init__(self, path: Path, keys: Keys, info: dict[str, str],
                 radii: tuple[float, float], overwrite: bool = False) -> None:
        super().__init__(name="jde-record-writer", daemon=True)
        self.keys = keys
        self.radii = radii
        self.inbox: queue.Queue[tuple[str, str, Any, float] | None] = queue.Queue()
        self.context = Context()
        self.mcap = foxglove.open_mcap(path, allow_overwrite=overwrite, context=self.context)
        self.mcap.write_metadata(INFO, info)
        self.out = FoxgloveOut(self.context)
        self.channels: dict[str, Channel] = {}
        self.messages = 0
        self.error: Exception | None = None
        # Decoded state needed by Foxglove's channels and by the recorder's queries.
        self.trail = Trail()
        self.trail_sent = (-1, 0)
        self.tree: protocol.TreeReply | None = None
        self.states: dict[str, protocol.StateChange] = {}
        self.clock: protocol.Clock | None = None
        self.stats: SimStats | None = None
        self.movers: MoverStates | None = None
        self.intruder: robot_messages.Pose | None = None
        self.controller = ""
        self.run_id: int | None = None
        self.last_pose_stamp = -1.0
        self.goal_id = 0
        self.finished_goal: int | None = None  # a run ended: its trace is wanted
        self.traced: set[int] = set()  # goals whose final trace is in the file
        self.map_wanted = True
        self._next: dict[str, float] = {}

    def put(self, kind: str, key: str, data: Any) -> None:
        self.inbox.put((kind, key, data, time.time()))

    def close(self) -> None:
        self.inbox.put(None)
        self.join(timeout=30.0)

    def run(self) -> None:
        next_flush = time.monotonic() + FLUSH_S
        try:
            while True:
                try:
                    item = self.inbox.get(timeout=max(0.0, next_flush - time.monotonic()))
                except queue.Empty:
                    item = ()
                if item is None:
                    break
                if item:
                    self._write(*item)
                if time.monotonic() >= next_flush:
                    self._trail(time.time())
                    self.mcap.flush()
                    next_flush = time.monotonic() + FLUSH_S
            self._trail(time.time())
        except Exception as error:  # noqa: BLE001 - reported by the main thread
            self.error = error
            log.error("recording failed: %s", error)
        finally:
            self.mcap.close()

    def _channel(self, kind: str, key: str) -> Channel:
        topic = key + {SAMPLE: "", REPLY_KIND: REPLY, ALIVE_KIND: ALIVE}[kind]
        channel = self.channels.get(topic)
        if channel is None:
            cls = message_type(self.keys, key) if kind != ALIVE_KIND else None
            name = f"jde.{cls.__name__}" if cls is not None else (
                "jde.Liveliness" if kind == ALIVE_KIND else "jde.Unknown")
            channel = Channel(topic, message_encoding=RAW_ENCODING, context=self.context,
                              schema=Schema(name=name, encoding="", data=b""),
                              metadata={"jde.kind": kind, "jde.key": key,
                                        "jde.robot": self.keys.robot})
            self.channels[topic] = channel
        return channel

    def _write(self, kind: str, key: str, data: Any, wall: float) -> None:
        raw = msgpack.packb({"alive": bool(data)}) if kind == ALIVE_KIND else data
        self._channel(kind, key).log(raw, log_time=int(wall * 1e9))
        self.messages += 1
        if kind != ALIVE_KIND:
            with contextlib.suppress(MalformedMessage):
                self._convert(key, raw, wall)

    def _throttled(self, name: str, wall: float) -> bool:
        if wall < self._next.get(name, 0.0):
            return True
        self._next[name] = wall + THROTTLED_S
        return False

    def _convert(self, key: str, raw: bytes, wall: float) -> None:
        """Foxglove's channels from one raw message (decoded only when one is fed by it)."""
        keys, out = self.keys, self.out
        if key == keys.laser:
            out.scan(robot_messages.LaserScan.decode(raw), wall)
        elif key == keys.pose:
            pose = robot_messages.Pose.decode(raw)
            if pose.stamp + 1e-6 < self.last_pose_stamp:
                self.trail.clear()
            self.last_pose_stamp = pose.stamp
            self.trail.add(pose.x, pose.y, pose.controller)
            out.pose(pose, wall)
            self.controller = pose.controller
            radius, footprint = described_body(self._vff_params()) or (self.radii[0], [])
            out.robot_shape(radius, self._security(), pose.controller, wall, footprint)
        elif key == keys.clock:
            clock = protocol.Clock.decode(raw)
            if self.run_id is not None and clock.run != self.run_id:
                self.map_wanted = True
                self.trail.clear()
            self.run_id, self.clock = clock.run, clock
            if not self._throttled("sim", wall):
                out.sim(clock, self.stats, wall)
        elif key == keys.sim_stats:
            self.stats = SimStats.decode(raw)
        elif key in (keys.movers, keys.intruder_pose):
            if key == keys.movers:
                self.movers = MoverStates.decode(raw)
            else:
                self.intruder = robot_messages.Pose.decode(raw)
            if not self._throttled("obstacles", wall):
                out.obstacles(self.movers, self.intruder, self.radii[1], wall)
        elif key == keys.schema_status(NAVIGATION):
            status = NavigationStatus.decode(raw)
            if status.goal_id and status.goal_id != self.goal_id:
                self.goal_id = status.goal_id
                self.trail.clear()
            if NavigationPhase(status.phase).done and status.goal_id \
                    and status.goal_id not in self.traced:
                self.finished_goal = status.goal_id
            out.navigation(status, wall)
        elif key.startswith(f"{keys.prefix}/state/"):
            change = protocol.StateChange.decode(raw)
            self.states[change.name] = change
            self._schemas(wall)
        elif key == keys.runtime_tree:
            self.tree = protocol.TreeReply.decode(raw)
            self.states.clear()
            self._schemas(wall)
        elif key == keys.map:
            out.occupancy(robot_messages.OccupancyGrid.decode(raw), wall)
        elif key == keys.stimulus("gradient"):
            out.field(GradientField.decode(raw), wall)
        elif key == keys.schema_trace(NAVIGATION):
            trace = RunTrace.decode(raw)
            if NavigationPhase(trace.phase).done:
                self.traced.add(trace.goal_id)
            if trace.goal_id == self.finished_goal:
                self.finished_goal = None

    def _schemas(self, wall: float) -> None:
        rows = schema_rows(self.tree, self.states, {}, {}, self.clock.stamp
                           if self.clock else None)
        self.out.schemas(rows, self.tree.motor_owner if self.tree else "",
                         self.clock.stamp if self.clock else None, wall)

    def _vff(self) -> protocol.SchemaInfo | None:
        return next((i for i in self.tree.schemas if i.name == "vff"), None) if self.tree \
            else None

    def _vff_params(self) -> dict[str, Any]:
        info = self._vff()
        return dict(info.params) if info is not None else {}

    def _security(self) -> dict[str, Any] | None:
        info = self._vff()
        if info is None:
            return None
        state = self.states.get("vff")
        return security_rectangle(info.params, state.state if state else info.state)

    def _trail(self, wall: float) -> None:
        epoch, index = self.trail_sent
        trail = self.trail
        start = index if epoch == trail.epoch else 0
        points = trail.points[start:]
        if points or epoch != trail.epoch:
            self.out.trail(trail.epoch, start, points, trail.owners, wall)
        self.trail_sent = (trail.epoch, start + len(points))


class Recorder:
    """Records one robot into ``path`` until :meth:`stop` (or its ``stop`` event)."""

    def __init__(self, settings: ZenohSettings, path: Path, stop: threading.Event | None = None,
                 radii: tuple[float, float] = (0.25, 0.25), overwrite: bool = False) -> None:
        self.keys = Keys(settings.robot, settings.user)  # (its role's tree lane)
        self.stop_event = stop or threading.Event()
        info = {"robot": self.keys.robot, "router": settings.router,
                "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "format": "jde-nav/1"}
        self.writer = Writer(path, self.keys, info, radii, overwrite)
        self.source = Source(settings, [self.keys.everything], self._on_sample,
                             self._on_alive, self.stop_event)
        self.source.pollers += [Poller(TREE_PERIOD_S, self._poll_tree),
                                Poller(0.5, self._poll_map),
                                Poller(0.5, self._poll_trace)]
        self._trace_since: tuple[int, float] | None = None
        self._started = False
        self._asked_start = False

    def _on_sample(self, key: str, raw: bytes) -> None:
        self.writer.put(SAMPLE, key, raw)

    def _on_alive(self, key: str, alive: bool) -> None:
        self.writer.put(ALIVE_KIND, key, alive)
        if key == self.keys.sim_alive and alive:
            self.writer.map_wanted = True

    def _reply(self, session: zenoh.Session, key: str, timeout: float = 2.0,
               ask: str | None = None) -> bytes | None:
        """The reply to a query on ``ask`` (default ``key``), recorded under ``key``."""
        raw = query_raw(session, ask or key, timeout)
        if raw is not None:
            self.writer.put(REPLY_KIND, key, raw)
        return raw

    def _poll_tree(self, session: zenoh.Session) -> None:
        self._reply(session, self.keys.runtime_tree, timeout=1.0, ask=self.keys.tree)
        if not self._asked_start:  # whatever was there before the recording started
            self._asked_start = True
            self._reply(session, self.keys.stimulus("gradient"))
            self._reply(session, self.keys.schema_trace(NAVIGATION))

    def _poll_map(self, session: zenoh.Session) -> None:
        if self.writer.map_wanted:
            self.writer.map_wanted = False
            if self._reply(session, self.keys.map) is None:
                self.writer.map_wanted = True

    def _poll_trace(self, session: zenoh.Session) -> None:
        wanted = self.writer.finished_goal
        if wanted is None:
            self._trace_since = None
            return
        if self._trace_since is None or self._trace_since[0] != wanted:
            self._trace_since = (wanted, time.monotonic())
        if time.monotonic() - self._trace_since[1] > TRACE_WAIT_S:
            log.warning("Navigation served no trace of goal %d", wanted)
            self.writer.finished_goal = None
            return
        raw = query_raw(session, self.keys.schema_trace(NAVIGATION), timeout=2.0)
        if raw is None:
            return
        try:
            trace = RunTrace.decode(raw)
        except MalformedMessage:
            return
        if trace.goal_id == wanted:  # the finished run's own trace, not the one before
            self.writer.traced.add(wanted)
            self.writer.put(REPLY_KIND, self.keys.schema_trace(NAVIGATION), raw)
            self.writer.finished_goal = None

    def wait_trace(self, timeout: float) -> bool:
        """Until the trace of the last finished run is recorded (True) or ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while self.writer.finished_goal is not None or not self.writer.inbox.empty():
            if time.monotonic() > deadline or self.stop_event.wait(0.1):
                return False
        return True

    def start(self) -> None:
        """Open the file's writer and the session (waits for the router)."""
        self.writer.start()
        self._started = True
        self.source.open()

    def poll(self, until: float | None = None) -> None:
        """Run the queries until stopped or the monotonic time ``until``."""
        if until is not None:
            def deadline(_session: zenoh.Session) -> None:
                if time.monotonic() >= until:
                    self.stop_event.set()
            self.source.pollers.append(Poller(0.1, deadline))
        self.source.poll()

    def finish(self) -> int:
        """Last tree and trace, close the session and the file; the messages written."""
        session = self.source.session
        if session is not None:
            try:
                self._reply(session, self.keys.runtime_tree, timeout=1.0, ask=self.keys.tree)
                self._reply(session, self.keys.schema_trace(NAVIGATION), timeout=2.0)
            except zenoh.ZError:
                pass
        self.source.close()
        if self._started:
            self.writer.close()
        if self.writer.error is not None:
            raise RuntimeError(str(self.writer.error))
        return self.writer.messages


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="jde record",
        description="Record every message of a robot (jde/<robot>/**, raw msgpack: replay is "
                    "exact) plus Foxglove channels (map and field grids, laser, robot pose, "
                    "route, trail, schema states, navigation status) into an MCAP file, "
                    "written as it goes. Open it in Foxglove, or replay it with `jde replay`.",
        epilog="example: jde record --out run.mcap --duration 120")
    add_zenoh_arguments(parser)
    parser.add_argument("--out", required=True, metavar="RUN.mcap", type=Path,
                        help="the recording to write")
    parser.add_argument("--duration", type=positive, metavar="S",
                        help="stop after S wall seconds (default: until Ctrl-C / SIGTERM)")
    parser.add_argument("--force", action="store_true", help="overwrite RUN.mcap if it exists")
    parser.add_argument("--numbered", action="store_true",
                        help="if RUN.mcap exists, write RUN-2.mcap (RUN-3.mcap, ...) instead, "
                             "so a restarted recorder keeps what the one before wrote")
    parser.add_argument("--params", metavar="FILE", default=os.environ.get("JDE_PARAMS"),
                        help="parameter YAML keyed by node (robot and intruder radius)")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    return parser


def numbered(path: Path) -> Path:
    """``path``, or the first free ``STEM-N.mcap`` beside it."""
    number = 2
    while path.exists():
        path = path.with_name(f"{path.stem.rsplit('-', 1)[0] if number > 2 else path.stem}"
                              f"-{number}{path.suffix}")
        number += 1
    return path


def check_output(path: Path, force: bool = False) -> None:
    """ValueError (one line) when ``path`` cannot be recorded to."""
    if path.exists() and not force:
        raise ValueError(f"{path} exists (use --force to overwrite it)")
    if path.is_dir():
        raise ValueError(f"{path} is a directory")
    if not path.parent.resolve().is_dir():
        raise ValueError(f"no directory {path.parent} for {path.name}")


def prepare_output(args: argparse.Namespace) -> None:
    """``--out`` numbered when asked (``--numbered``, unless ``--force``), and writable."""
    if args.numbered and not args.force:
        args.out = numbered(args.out)
    check_output(args.out, args.force)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    started = start_live("jde record", args, prepare_output)
    if started is None:
        return EXIT_USAGE
    body, settings, stop = started
    began = time.monotonic()
    try:
        recorder = Recorder(settings, args.out, stop, body, overwrite=args.force)
    except Exception as error:  # noqa: BLE001 - foxglove-sdk's own error types
        print(f"jde record: error: cannot write {args.out}: {error}", file=sys.stderr)
        return EXIT_FAILED
    failure, count = "", 0
    try:
        recorder.start()
        print(f"jde record: recording robot {settings.robot!r} from {settings.router} to "
              f"{args.out}", flush=True)
        recorder.poll(began + args.duration if args.duration else None)
    except ConnectionError:
        pass  # stopped before the router came up: an empty recording
    finally:
        try:
            count = recorder.finish()
        except RuntimeError as error:
            failure = str(error)
    if failure:
        print(f"jde record: error: {failure}", file=sys.stderr)
        return EXIT_FAILED
    print(f"jde record: wrote {args.out}: {count} raw messages (and their Foxglove channels) "
          f"in {time.monotonic() - began:.1f} s", flush=True)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
