"""Recordings without a stack: the writer's file read back with the ``mcap`` library (raw
channels byte for byte, Foxglove channels with their schemas), and a recorder killed in the
middle leaving a file readable up to its last chunk."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import msgpack
import numpy as np
from mcap.reader import make_reader

from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import Clock, SchemaInfo, TreeReply
from maps import load_map
from robot_interface.messages import LaserScan, Pose
from schemas.navigation_messages import NavigationStatus
from tests.conftest import REPO
from viewer.foxglove_out import TOPICS
from viewer.record import Writer
from viewer.recording import Contents, raw_records

KEYS = Keys("rec")


def scan(seq: int, x: float) -> bytes:
    ranges = np.full(180, 8.0, np.float32)
    ranges[90] = 1.5
    return LaserScan(stamp=seq * 0.1, seq=seq, angle_min=-math.pi / 2,
                     angle_increment=math.pi / 179, range_max=8.0, count=180,
                     ranges=ranges.tobytes(), x=x, y=2.0).encode()


def test_a_recording_holds_the_raw_bytes_and_foxglove_channels(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    writer = Writer(path, KEYS, {"robot": KEYS.robot}, (0.25, 0.25))
    writer.start()
    sent: list[tuple[str, str, bytes]] = []

    def put(kind: str, key: str, data: object) -> None:
        writer.put(kind, key, data)
        sent.append((kind, key, msgpack.packb({"alive": data}) if kind == "alive" else data))

    put("alive", KEYS.sim_alive, True)
    put("reply", KEYS.map, load_map("small").to_message(1).encode())
    put("reply", KEYS.runtime_tree, TreeReply(schemas=[SchemaInfo(
        name="navigation", kind="actuation", state="ACTIVE", period=0.2)]).encode())
    put("sample", KEYS.schema_status("navigation"),
        NavigationStatus(goal_id=3, phase="driving", distance_left=2.0).encode())
    for i in range(1, 21):
        put("sample", KEYS.clock, Clock(stamp=i * 0.1, rate=5.0).encode())
        put("sample", KEYS.pose, Pose(stamp=i * 0.1, x=1.0 + 0.1 * i, y=2.0,
                                      controller="vff" if i > 10 else "follow-gradient").encode())
        put("sample", KEYS.laser, scan(i, 1.0 + 0.1 * i))
    put("alive", KEYS.sim_alive, False)
    writer.close()
    assert writer.error is None

    summary = make_reader(open(path, "rb")).get_summary()  # noqa: SIM115 - read at once
    assert summary is not None
    by_topic = {channel.topic: (summary.schemas[channel.schema_id].name,
                                channel.message_encoding)
                for channel in summary.channels.values()}
    assert by_topic["jde/rec/sensors/laser"] == ("jde.LaserScan", "msgpack")
    assert by_topic["jde/rec/runtime/tree#reply"] == ("jde.TreeReply", "msgpack")
    assert by_topic["jde/rec/sim/alive#alive"] == ("jde.Liveliness", "msgpack")
    for topic in ("/map", "/laser", "/tf", "/robot", "/trail", "/robot_shape", "/schemas",
                  "/navigation", "/sim"):
        assert by_topic[topic][0] == TOPICS[topic], topic
    assert by_topic["/laser"][1] == "protobuf" and by_topic["/navigation"][1] == "json"
    counts = summary.statistics.channel_message_counts
    laser_id = next(c.id for c in summary.channels.values() if c.topic == "/laser")
    assert counts[laser_id] == 20  # every scan converted, not a sample of them

    contents = Contents()
    back = [(r.kind, r.key, r.data) for r in raw_records(path, contents)]
    assert back == sent  # exact bytes, in order
    assert contents.info["robot"] == "rec" and not contents.truncated


def test_a_killed_recorder_leaves_a_file_readable_up_to_its_last_chunk(tmp_path: Path) -> None:
    path = tmp_path / "crash.mcap"
    script = textwrap.dedent(f"""
        import os, signal, sys, time
        from jde_runtime.wire.keys import Keys
        from jde_runtime.wire.runtime_messages import Clock
        from viewer.record import Writer
        from viewer.recording import Contents, raw_records
        writer = Writer({str(path)!r}, Keys("rec"), {{"robot": "rec"}}, (0.25, 0.25))
        writer.start()
        for i in range(500):
            writer.put("sample", "jde/rec/sim/clock", Clock(stamp=i * 0.02).encode())
        # The writer closes its chunk every second: wait (bounded) until the file itself
        # holds the 500, as another reader would see it, then write on and die mid-chunk.
        deadline = time.monotonic() + 15.0
        while len(list(raw_records({str(path)!r}, Contents()))) < 500:
            if time.monotonic() > deadline:
                sys.exit(3)  # never flushed
            time.sleep(0.05)
        for i in range(500, 600):
            writer.put("sample", "jde/rec/sim/clock", Clock(stamp=i * 0.02).encode())
        time.sleep(0.2)
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    process = subprocess.run([sys.executable, "-c", script], cwd=REPO, timeout=60,
                             env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert process.returncode == -9
    contents = Contents()
    stamps = [Clock.decode(r.data).stamp for r in raw_records(path, contents)]
    assert contents.truncated  # no summary, a chunk never finished
    assert len(stamps) >= 500 and stamps[:500] == [i * 0.02 for i in range(500)]
