"""``jde replay``: a recording republished over Zenoh, on sim time, as if the stack ran.

Every raw sample goes out on its key again (exact bytes), paced by the recorded sim clock:
``--rate R`` sim seconds per wall second (0 = as fast as possible). Recorded query replies
answer the same queries (the runtime's tree, the map, Navigation's trace, the stimuli) with
the latest reply recorded up to the replay's position; the tree's wall times are shifted so
iteration ages read as they did. Recorded liveliness tokens are declared and undeclared, so
``jde view``, ``jde-ctl status`` and ``jde-ctl trace`` work on a replay as on a live run.
``--robot`` replays under another robot name, beside a live stack.

By default the replay hosts the Zenoh router on ``--router`` (as ``jde up`` does) and, once
the recording is over, goes on answering queries in its final state until Ctrl-C.

Exit status: 0 done, 1 the replay failed, 2 bad arguments or a live stack under that name.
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
from collections.abc import Iterable
from dataclasses import replace
from pathlib import Path

import msgpack
import zenoh

from jde_runtime.plumbing.process import setup_logging, stop_on_signals
from jde_runtime.security.credentials import process_credentials
from jde_runtime.security.exposure import check_exposure
from jde_runtime.transport.zenoh_session import (
    DEFAULT_ROUTER,
    ZenohSettings,
    check_endpoint,
    open_session,
)
from jde_runtime.wire.codec import MalformedMessage
from jde_runtime.wire.keys import Keys, check_name
from jde_runtime.wire.runtime_messages import Clock, TreeReply
from operator_tools.command_line import OneLineParser, non_negative
from viewer.recording import ALIVE_KIND, REPLY_KIND, Contents, RawRecord, raw_records
from viewer.topics import rebase

log = logging.getLogger("jde.replay")
SETTLE_S = 0.5  # s wall after declaring, before the first sample (subscribers hear it)
NO_CLOCK_S = 0.2  # s wall without a recorded Clock: pace by the recorder's wall clock
EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class Timeline:
    """Play time of each record (s from the start of the recording): the recorded sim
    clock, continued across simulator resets (where sim time restarts at 0); where no clock
    was flowing, the recorder's wall time scaled by the last measured sim rate."""

    def __init__(self, clock_key: str) -> None:
        self.clock_key = clock_key
        self.offset = 0.0  # s added to the clock after resets
        self.last_stamp: float | None = None
        self.tau = 0.0  # s, play time of the last record
        self.clock_log: int | None = None  # ns, when the last Clock was recorded
        self.clock_tau = 0.0
        self.rate = 1.0

    def at(self, record: RawRecord) -> float:
        if record.kind == "sample" and record.key == self.clock_key:
            try:
                clock = Clock.decode(record.data)
            except MalformedMessage:
                return self.tau
            if self.last_stamp is None:
                self.offset = self.tau - clock.stamp  # play time goes on from where it was
            elif clock.stamp < self.last_stamp:
                self.offset += self.last_stamp - clock.stamp  # continue after a reset
            self.last_stamp = clock.stamp
            self.clock_tau = max(self.tau, clock.stamp + self.offset)
            self.clock_log = record.log_time
            self.rate = clock.rate if clock.rate > 0 else self.rate
            self.tau = self.clock_tau
        elif self.clock_log is not None:
            silent = (record.log_time - self.clock_log) / 1e9
            if silent > NO_CLOCK_S:
                self.tau = max(self.tau, self.clock_tau + silent * self.rate)
        return self.tau


class Replayer:
    """Republishes ``records`` of robot ``source`` as robot ``target`` on ``session``."""

    def __init__(self, session: zenoh.Session, source: Keys, target: Keys, rate: float,
                 stop: threading.Event) -> None:
        self.session = session
        self.source, self.target = source, target
        self.rate = rate
        self.stop = stop
        self.publishers: dict[str, zenoh.Publisher] = {}
        self.queryables: dict[str, object] = {}
        self.tokens: dict[str, object] = {}
        self.latest: dict[str, bytes] = {}  # target key → latest reply (or stimulus sample)
        self.position_wall = 0.0  # s, recorder wall time of the last record played
        self.queries: queue.Queue[tuple[str, zenoh.Query] | None] = queue.Queue()
        self.answerer = threading.Thread(target=self._answer, name="jde-replay-queries",
                                         daemon=True)
        self.count = 0
        self.sim_span = 0.0

    # --- queries: queued by the callback, answered by a thread of ours ---------------------
    def _serve(self, key: str) -> None:
        if key not in self.queryables:
            self.queryables[key] = self.session.declare_queryable(
                key, lambda query, key=key: self.queries.put((key, query)))

    def _answer(self) -> None:
        while (item := self.queries.get()) is not None:
            key, query = item
            try:
                data = self.latest.get(key)
                if data is not None:
                    query.reply(key, self._now(key, data))
            except zenoh.ZError as error:
                log.debug("could not answer %s: %s", key, error)
            finally:
                query.drop()

    def _now(self, key: str, data: bytes) -> bytes:
        """A tree reply with its wall times moved to now (ages as recorded)."""
        if key != self.target.runtime_tree or not self.position_wall:
            return data
        try:
            tree = TreeReply.decode(data)
        except MalformedMessage:
            return data
        shift = time.time() - self.position_wall
        schemas = [replace(info, last_iteration_wall=info.last_iteration_wall + shift)
                   if info.last_iteration_wall >= 0 else info for info in tree.schemas]
        return replace(tree, schemas=schemas).encode()

    # --- playing ---------------------------------------------------------------------------
    def play(self, records: Iterable[RawRecord]) -> None:
        self.answerer.start()
        timeline = Timeline(self.source.clock)
        started_wall = None
        first_tau = None
        stimulus = f"{self.target.prefix}/stimulus/"
        for record in records:
            if self.stop.is_set():
                break
            tau = timeline.at(record)
            if first_tau is None:
                first_tau, started_wall = tau, time.monotonic()
            if self.rate > 0:
                due = started_wall + (tau - first_tau) / self.rate
                wait = due - time.monotonic()
                if wait > 0 and self.stop.wait(wait):
                    break
            self._one(record, stimulus)
            self.sim_span = tau - first_tau

    def _one(self, record: RawRecord, stimulus: str) -> None:
        key = rebase(record.key, self.source, self.target)
        self.position_wall = record.log_time / 1e9
        if record.kind == ALIVE_KIND:
            alive = bool(msgpack.unpackb(record.data).get("alive"))
            if alive and key not in self.tokens:
                self.tokens[key] = self.session.liveliness().declare_token(key)
            elif not alive and key in self.tokens:
                self.tokens.pop(key).undeclare()
        elif record.kind == REPLY_KIND:
            self.latest[key] = record.data
            self._serve(key)
        else:
            publisher = self.publishers.get(key)
            if publisher is None:
                publisher = self.publishers[key] = self.session.declare_publisher(
                    key, congestion_control=zenoh.CongestionControl.BLOCK)
            publisher.put(record.data)
            if key.startswith(stimulus):  # a stimulus is also served to late subscribers
                self.latest[key] = record.data
                self._serve(key)
        self.count += 1

    def close(self) -> None:
        self.queries.put(None)
        self.answerer.join(timeout=2.0)
        for entity in [*self.tokens.values(), *self.queryables.values(),
                       *self.publishers.values()]:
            with contextlib.suppress(zenoh.ZError):
                entity.undeclare()  # type: ignore[attr-defined]


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="jde replay",
        description="Republish a recording made by `jde record` over Zenoh, paced by its sim "
                    "clock, and answer the queries the stack answered (tree, map, trace), so "
                    "`jde view`, `jde-ctl status` and `jde-ctl trace` work on it.",
        epilog="example: jde replay run.mcap --rate 2, then jde view / jde-ctl status")
    parser.add_argument("recording", metavar="RUN.mcap", type=Path, help="the recording")
    parser.add_argument("--rate", type=non_negative, default=1.0,
                        help="sim seconds per wall second (default %(default)s; 0 = as fast "
                             "as possible)")
    parser.add_argument("--router", default=os.environ.get("JDE_ROUTER", DEFAULT_ROUTER),
                        help="Zenoh endpoint: hosted by the replay unless --external-router "
                             "(env JDE_ROUTER; default %(default)s)")
    parser.add_argument("--external-router", action="store_true",
                        help="connect to a running router instead of hosting one")
    parser.add_argument("--robot", help="replay under this robot name (default: the recorded "
                                        "one)")
    parser.add_argument("--insecure", action="store_true",
                        default=os.environ.get("JDE_INSECURE") == "1",
                        help="allow a router beyond loopback without credentials (env "
                             "JDE_INSECURE=1)")
    parser.add_argument("--once", action="store_true",
                        help="exit when the recording is over (default: keep answering "
                             "queries until Ctrl-C)")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    return parser


def recorded_robot(path: Path) -> tuple[str, Contents]:
    """The robot name of a recording (its metadata, else its first key)."""
    contents = Contents()
    for record in raw_records(path, contents):
        robot = contents.info.get("robot") or record.key.split("/")[1]
        return robot, contents
    if contents.info.get("robot"):
        return contents.info["robot"], contents
    raise ValueError(f"{path} holds no jde-nav messages"
                     + (" (the file is cut short)" if contents.truncated else ""))


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        hosted = not args.external_router  # (a hosted replay router has no users file)
        user, password = process_credentials()
        check_exposure(check_endpoint(args.router), host_router=hosted,
                       authenticated=not hosted and bool(user), insecure=args.insecure)
        if not args.recording.is_file():
            raise ValueError(f"no recording {args.recording}")
        robot, _ = recorded_robot(args.recording)
        source = Keys(check_name(robot, "recorded robot name"))
        target = Keys(args.robot) if args.robot else source
    except (ValueError, OSError) as error:
        print(f"jde replay: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    setup_logging("jde.replay", args.verbose)
    stop = stop_on_signals()
    settings = ZenohSettings(router=args.router, robot=target.robot,
                             user=user, password=password)
    try:
        session = open_session(settings, host_router=not args.external_router, stop=stop,
                               wait_s=10.0)
    except ConnectionError as error:
        hint = "" if args.external_router else " (a router runs there? add --external-router)"
        print(f"jde replay: error: {error}{hint}", file=sys.stderr)
        return EXIT_FAILED
    try:
        if any(reply.ok is not None for reply in
               session.liveliness().get(target.runtime_alive, timeout=1.0)):
            print(f"jde replay: error: a live stack runs robot {target.robot!r} at "
                  f"{args.router}: replay under another --robot", file=sys.stderr)
            return EXIT_USAGE
        replayer = Replayer(session, source, target, args.rate, stop)
        stop.wait(SETTLE_S)
        print(f"jde replay: {args.recording} (robot {source.robot!r}"
              f"{' as ' + repr(target.robot) if target.robot != source.robot else ''}) at "
              f"{'max' if args.rate == 0 else f'×{args.rate:g}'} on {args.router}", flush=True)
        began = time.monotonic()
        contents = Contents()
        try:
            replayer.play(raw_records(args.recording, contents))
            cut = " (the file was cut short: replayed up to its last chunk)" \
                if contents.truncated else ""
            print(f"jde replay: replayed {replayer.count} messages, {replayer.sim_span:.1f} s "
                  f"of sim time in {time.monotonic() - began:.1f} s{cut}", flush=True)
            if not args.once and not stop.is_set():
                print("jde replay: holding the final state (queries answered); Ctrl-C to stop",
                      flush=True)
                stop.wait()
        finally:
            replayer.close()
    finally:
        session.close()
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
