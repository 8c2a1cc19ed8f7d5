"""The viewer against a real stack (runtime, simulator and every registered schema as processes on
the small map at 5× sim rate, shared by the tests of this module): the page in headless
Chromium (map and tree drawn, a click sends a goal, "arrived" shows), a recording read back
with ``mcap`` and replayed under another robot name (``jde-ctl status`` and ``trace`` on the
replay; the replayed trace is the original one), and Foxglove's WebSocket protocol."""

from __future__ import annotations

import asyncio
import bisect
import json
import math
import os
import re
import shutil
import struct
import subprocess
import sys
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import zenoh
from mcap.reader import make_reader

from harness.stack import StackClient, start_stack
from jde_runtime.transport.zenoh_session import ZenohSettings, make_config
from robot_interface.messages import Pose
from schemas.navigation_messages import RunTrace
from tests.conftest import REPO, Processes, free_port, wait_until
from viewer.foxglove_out import TOPICS

GOALS = ((8.0, 4.0), (2.0, 2.0))  # m: the small map's east and west rooms
ARRIVE_S = 90.0  # s wall, bounded waits on a loaded machine
BROWSER_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--no-first-run"]


@dataclass
class Live:
    processes: Processes
    stack: StackClient
    session: zenoh.Session
    endpoint: str
    robot: str

    def far_goal(self) -> tuple[float, float]:
        """The goal of GOALS furthest from the robot (each test drives somewhere)."""
        pose = self.stack.last_pose()
        assert pose is not None
        return max(GOALS, key=lambda g: math.hypot(g[0] - pose.x, g[1] - pose.y))

    def wait_log(self, label: str, text: str, timeout: float = 30.0) -> None:
        wait_until(lambda: text in self.processes.log(label), timeout, interval=0.1,
                   what=f"{text!r} from {label}: {self.processes.log(label)[-500:]}")

    def ctl(self, *args: str) -> subprocess.CompletedProcess[str]:
        env = dict(os.environ, JDE_ROUTER=self.endpoint, PYTHONPATH=str(REPO))
        return subprocess.run([sys.executable, "-m", "operator_tools.ctl", *args], cwd=REPO,
                              env=env,
                              capture_output=True, text=True, timeout=60)


@pytest.fixture(scope="module")
def live(router_endpoint: str, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Live]:
    robot = f"view{os.getpid()}"
    logs = tmp_path_factory.mktemp("viewer-stack")
    processes = Processes(router_endpoint, robot, logs)
    session = zenoh.open(make_config(ZenohSettings(router=router_endpoint)))
    stack = StackClient(session, robot)
    try:
        start_stack(processes, "small", rate=5.0, trace_dir=str(logs / "traces"))
        stack.wait_ready()
        yield Live(processes, stack, session, router_endpoint, robot)
    finally:
        stack.close()
        processes.stop_all()
        session.close()
        for label, process in processes.started:
            if process.returncode not in (0, -15):
                sys.stderr.write(f"\n----- {label} log -----\n{processes.log(label)[-3000:]}\n")


def chromium() -> str:
    path = os.environ.get("JDE_CHROMIUM") or shutil.which("chromium") or shutil.which(
        "chromium-browser")
    if path is None:
        pytest.skip("no Chromium browser installed (Debian: apt-get install chromium; "
                    ".ci/run installs it)")
    return path


def test_the_page_draws_the_robot_and_a_click_sends_it_there(live: Live,
                                                             tmp_path: Path) -> None:
    browser = chromium()
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="playwright not installed (pip install playwright)")
    port = free_port()
    live.processes.start("view", "viewer.web", "--port", str(port))
    live.wait_log("view", "serving http://")
    goal = live.far_goal()
    with sync_api.sync_playwright() as driver:
        context = driver.chromium.launch_persistent_context(
            str(tmp_path / "profile"), executable_path=browser, headless=True,
            args=BROWSER_ARGS, viewport={"width": 1400, "height": 900})
        try:
            page = context.new_page()
            page.goto(f"http://127.0.0.1:{port}/")
            page.wait_for_function("jdeView.mapLoaded && jdeView.treeRows >= 4 && "
                                   "jdeView.frames >= 3", timeout=30_000)
            tree = page.inner_text("#tree-body")
            for name in ("navigation", "build-gradient", "follow-gradient", "vff"):
                assert name in tree
            dark = page.evaluate("""() => {
                const c = document.getElementById('map');
                const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
                let n = 0;
                for (let i = 0; i < d.length; i += 4) if (d[i] + d[i+1] + d[i+2] < 200) n++;
                return n / (d.length / 4); }""")
            assert 0.02 < dark < 0.6, f"walls cover {dark:.0%} of the canvas"
            x, y = page.evaluate(f"jdeView.worldToCanvas({goal[0]}, {goal[1]})")
            box = page.locator("#map").bounding_box()
            page.mouse.click(box["x"] + x, box["y"] + y)
            page.wait_for_function("document.getElementById('message').textContent"
                                   ".startsWith('goal ')", timeout=10_000)
            goal_id = page.inner_text("#message").split()[1].rstrip(":")
            page.wait_for_function(
                f"document.getElementById('nav-goal').textContent.startsWith('{goal_id}:') && "
                "document.getElementById('nav-phase').textContent === 'arrived'",
                timeout=ARRIVE_S * 1000)
            page.wait_for_timeout(500)  # a few more frames: the trail up to the goal
            latency = page.inner_text("#sim-latency")
            page.screenshot(path=str(tmp_path / "view.png"))
            owners = page.evaluate("jdeView.trailOwners")
            points = page.evaluate("jdeView.trailPoints")
        finally:
            context.close()
    assert (tmp_path / "view.png").stat().st_size > 10_000
    assert "follow-gradient" in owners and points > 20  # the trail of this run, coloured
    # The scan → command cell has a figure only once some command was computed from a scan
    # (VFF's): Follow-Gradient drives from the pose, and no figure is not "0.00 ms".
    figure = re.fullmatch(r"p50 ([\d.]+) ms, p99 ([\d.]+) ms \((\d+) commands\)", latency)
    assert latency == "– (no command computed from a scan yet)" or (
        figure and 0.0 < float(figure[1]) <= float(figure[2]) and int(figure[3]) > 0), latency
    pose = live.stack.last_pose()
    assert math.hypot(pose.x - goal[0], pose.y - goal[1]) < 0.6


def test_a_recording_reads_back_and_replays_the_run_and_its_trace(live: Live,
                                                                 tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    recorder = live.processes.start("record", "viewer.record", "--out", str(out))
    live.wait_log("record", "recording robot")
    goal = live.far_goal()
    goal_id = live.stack.send_goal(*goal)
    assert live.stack.wait_outcome(goal_id, ARRIVE_S).phase == "arrived"
    original = live.stack.trace(goal_id, timeout=30.0)
    assert live.processes.stop(recorder, timeout=20.0) == 0
    assert "wrote" in live.processes.log("record")

    summary = make_reader(open(out, "rb")).get_summary()  # noqa: SIM115 - read at once
    topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    prefix = f"jde/{live.robot}"
    for key, schema in (("sensors/laser", "jde.LaserScan"), ("sensors/pose", "jde.Pose"),
                        ("sim/clock", "jde.Clock"), ("schema/navigation/status",
                                                     "jde.NavigationStatus"),
                        ("state/vff", "jde.StateChange"), ("runtime/tree#reply", "jde.TreeReply"),
                        ("map#reply", "jde.OccupancyGrid"),
                        ("schema/navigation/trace#reply", "jde.RunTrace"),
                        ("stimulus/gradient", "jde.GradientField"),
                        ("schema/vff/alive#alive", "jde.Liveliness")):
        assert topics.get(f"{prefix}/{key}") == schema, key
    for topic in ("/map", "/field", "/laser", "/tf", "/robot", "/route", "/trail",
                  "/schemas", "/navigation", "/sim"):
        assert topics.get(topic) == TOPICS[topic], topic

    other = f"{live.robot}r"
    poses: list[Pose] = []
    lock = threading.Lock()

    def on_pose(sample: zenoh.Sample) -> None:
        with lock:
            poses.append(Pose.decode(sample.payload.to_bytes()))

    subscriber = live.session.declare_subscriber(f"jde/{other}/sensors/pose", on_pose)
    port = free_port()  # and a view of the replay, read by a page-like client
    live.processes.start("replay-view", "viewer.web", "--robot", other, "--port", str(port))
    live.wait_log("replay-view", "serving http://")
    page = PageReader(port)
    page.start()
    try:
        assert page.connected.wait(20.0)
        live.processes.start("replay", "viewer.replay", str(out), "--external-router",
                             "--robot", other, "--rate", "5")
        live.wait_log("replay", "holding the final state", timeout=60.0)
        status = live.ctl("--robot", other, "status")
        assert status.returncode == 0, status.stderr
        assert "navigation" in status.stdout and "simulator up" in status.stdout
        drawn = live.ctl("--robot", other, "trace", "--out", str(tmp_path / "replay.png"))
        assert drawn.returncode == 0, drawn.stderr
        assert f"goal {goal_id}, arrived" in drawn.stdout
        replayed = next(RunTrace.decode(reply.ok.payload.to_bytes()) for reply in
                        live.session.get(f"jde/{other}/schema/navigation/trace", timeout=5.0)
                        if reply.ok is not None)
        wait_until(lambda: page.seen("field") and (goal_id, "arrived") in page.phases, 20.0,
                   interval=0.1, what="the view of the replay showing the field and the arrival")
    finally:
        page.stop.set()
        subscriber.undeclare()
    assert page.seen("map") and page.tree_rows >= 4 and page.poses > 10
    assert (goal_id, "driving") in page.phases  # the run itself was shown, not only its end
    assert replayed == original  # samples, controllers, field and route, byte for byte
    with lock:
        heard = {round(p.stamp, 6): (p.x, p.y, p.controller) for p in poses}
    # The replay publishes every pose of the file, as it was.
    recorded = recorded_poses(out, f"{prefix}/sensors/pose")
    for stamp, pose in recorded.items():
        assert heard.get(stamp) == (pose.x, pose.y, pose.controller), stamp
    # The file holds the run Navigation traced. Live, the simulator sheds a sensor sample a
    # subscriber is too slow for (Zenoh's drop congestion control: a late scan is worthless
    # to a robot), so on a loaded machine the recorder may miss a few; none on a quiet one.
    names = original.controllers
    samples = original.samples_array().tolist()
    stamps = sorted(recorded)

    def recorded_at(stamp: float) -> Pose | None:
        """The recorded pose at a trace stamp (the trace keeps its stamps as float32)."""
        i = bisect.bisect_left(stamps, stamp)
        near = [s for s in stamps[max(0, i - 1):i + 1] if abs(s - stamp) < 1e-4]
        return recorded[near[0]] if near else None

    kept = [(pose, x, y, owner) for stamp, x, y, _, owner in samples
            if (pose := recorded_at(stamp)) is not None]
    assert len(kept) >= 0.95 * len(samples), (len(kept), len(samples))
    for pose, x, y, owner in kept:
        assert math.hypot(pose.x - x, pose.y - y) < 1e-4
        assert pose.controller == (names[int(owner)] if owner >= 0 else "")


class PageReader(threading.Thread):
    """What a page of ``jde view`` would receive: message types, tree size, poses, phase."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        self.url = f"ws://127.0.0.1:{port}/ws"
        self.stop = threading.Event()
        self.connected = threading.Event()
        self.types: set[str] = set()
        self.tree_rows = self.poses = 0
        self.phases: set[tuple[int, str]] = set()  # (goal_id, phase) shown

    def seen(self, kind: str) -> bool:
        return kind in self.types

    def run(self) -> None:
        from websockets.sync.client import connect
        with connect(self.url, max_size=2 ** 26) as ws:
            self.connected.set()
            while not self.stop.is_set():
                try:
                    message = json.loads(ws.recv(timeout=0.5))
                except TimeoutError:
                    continue
                if message["type"] == "field" and not message.get("png"):
                    continue  # "no field yet"
                self.types.add(message["type"])
                if message["type"] == "frame":
                    self.tree_rows = max(self.tree_rows, len(message["tree"]))
                    self.poses += message["pose"] is not None
                    nav = message["nav"] or {}
                    self.phases.add((nav.get("goal_id", 0), nav.get("phase", "")))


# --- Foxglove ---------------------------------------------------------------------------------
def protobuf_fields(data: bytes) -> dict[int, list[bytes | int]]:
    """Field number → raw values of a protobuf message (enough to read a few fields)."""
    fields: dict[int, list[bytes | int]] = {}
    index = 0

    def varint() -> int:
        nonlocal index
        value = shift = 0
        while True:
            byte = data[index]
            index += 1
            value |= (byte & 0x7F) << shift
            shift += 7
            if byte < 0x80:
                return value

    while index < len(data):
        tag = varint()
        number, wire = tag >> 3, tag & 7
        if wire == 0:
            value: bytes | int = varint()
        elif wire == 1:
            value, index = data[index:index + 8], index + 8
        elif wire == 2:
            length = varint()
            value, index = data[index:index + length], index + length
        elif wire == 5:
            value, index = data[index:index + 4], index + 4
        else:
            raise ValueError(f"wire type {wire}")
        fields.setdefault(number, []).append(value)
    return fields


def test_foxglove_clients_subscribe_and_receive_the_laser_and_the_map(live: Live) -> None:
    from foxglove.messages import LaserScan as FoxScan

    # Field numbers from foxglove-sdk's own encoder, not from memory.
    probe = protobuf_fields(FoxScan(frame_id="probe", ranges=[1.0, 2.0, 3.0]).encode())
    frame_field = next(n for n, v in probe.items() if v == [b"probe"])
    ranges_field = next(n for n, v in probe.items() if v and isinstance(v[0], bytes)
                        and len(v[0]) == 24)
    port, fox = free_port(), free_port()
    live.processes.start("fox-view", "viewer.web", "--port", str(port), "--foxglove",
                         "--foxglove-port", str(fox))
    live.wait_log("fox-view", "serving http://")

    async def talk() -> tuple[str, dict[str, dict], dict[str, bytes]]:
        import websockets
        async with websockets.connect(f"ws://127.0.0.1:{fox}",
                                      subprotocols=["foxglove.sdk.v1",
                                                    "foxglove.websocket.v1"]) as ws:
            channels: dict[str, dict] = {}
            while "/laser" not in channels or "/map" not in channels:
                message = json.loads(await asyncio.wait_for(ws.recv(), 10))
                if message["op"] == "advertise":
                    channels.update({c["topic"]: c for c in message["channels"]})
            wanted = {1: "/laser", 2: "/map"}
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": sub, "channelId": channels[topic]["id"]}
                for sub, topic in wanted.items()]}))
            got: dict[str, bytes] = {}
            while len(got) < len(wanted):
                message = await asyncio.wait_for(ws.recv(), 10)
                if isinstance(message, bytes) and message[0] == 1:  # message data
                    sub = struct.unpack_from("<I", message, 1)[0]
                    got.setdefault(wanted[sub], message[13:])
            return ws.subprotocol, channels, got

    subprotocol, channels, got = asyncio.run(talk())
    assert subprotocol in ("foxglove.sdk.v1", "foxglove.websocket.v1")
    for topic, schema in TOPICS.items():
        assert channels[topic]["schemaName"] == schema, topic
    assert channels["/laser"]["encoding"] == "protobuf"
    scan = protobuf_fields(got["/laser"])
    assert scan[frame_field] == [b"world"]
    assert len(scan[ranges_field][0]) == 8 * 180  # every beam of the simulator's laser
    grid = protobuf_fields(got["/map"])  # logged before we came: sent again on subscribe
    assert any(isinstance(v[0], bytes) and len(v[0]) == 200 * 160 for v in grid.values())


def recorded_poses(path: Path, topic: str) -> dict[float, Pose]:
    """The raw pose samples of a recording, by stamp (s, rounded to the µs)."""
    with open(path, "rb") as stream:
        return {round(pose.stamp, 6): pose for pose in (
            Pose.decode(message.data) for _, channel, message in
            make_reader(stream).iter_messages(topics=[topic]))}
