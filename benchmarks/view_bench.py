"""What watching costs the stack, and whether the page keeps up.

1. scan → command latency (the simulator's own figure, SimStats: a LaserScan's publication
   to the gated MotorCommand VFF computed from it reaching the simulator), VFF kept READY as
   in e2e_bench.py, on a fresh stack without and then with ``jde view`` attached and a page
   client reading every frame it pushes (plus a Foxglove client subscribed to every channel
   with ``--foxglove``). Printed: p50 / p99 of both runs and their ratio (with / without).
2. keeping up: the stack at ``--keepup-rate`` (20×) driving, ``jde view`` attached, a page
   client measuring frames per wall second and how far behind the sim clock each frame is
   (frame's clock against the clock this process hears directly at the same instant), and
   the CPU the view process uses.

    python benchmarks/view_bench.py [--samples 600] [--latency-rate 1] [--keepup-rate 20]
        [--keepup-s 20] [--foxglove] [--skip-latency] [--skip-keepup]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import msgpack
import numpy as np
from websockets.exceptions import ConnectionClosed

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from e2e_bench import (  # noqa: E402
    LEG_TIMEOUT_S,
    LEGS,
    ROBOT,
    VFF_BUSY,
    Stack,
    drive,
    free_port,
    latency_parser,
    run_parts,
    running_stack,
)

CLK_TCK = os.sysconf("SC_CLK_TCK")


class PageClient(threading.Thread):
    """Reads every frame ``jde view`` pushes, as a browser would (without drawing)."""

    def __init__(self, port: int, clock: list[float]) -> None:
        super().__init__(daemon=True)
        self.url = f"ws://127.0.0.1:{port}/ws"
        self.clock = clock  # [latest sim stamp heard directly]
        self.stop = threading.Event()
        self.frames: list[tuple[float, float]] = []  # (wall s, sim lag s)
        self.bytes = 0
        self.connected = threading.Event()

    def run(self) -> None:
        from websockets.sync.client import connect
        deadline = time.monotonic() + 60.0
        while not self.stop.is_set() and time.monotonic() < deadline:
            try:
                with connect(self.url, max_size=2 ** 26) as ws:
                    self.connected.set()
                    while not self.stop.is_set():
                        with contextlib.suppress(TimeoutError):
                            text = ws.recv(timeout=0.5)
                            self.bytes += len(text)
                            message = json.loads(text)
                            if message.get("type") == "frame" and message.get("clock"):
                                self.frames.append((time.monotonic(), self.clock[0]
                                                    - message["clock"]["stamp"]))
                    return
            except (OSError, ConnectionClosed):
                time.sleep(0.3)


class FoxgloveClient(threading.Thread):
    """Subscribes to every channel of the Foxglove server and reads what comes."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        self.url = f"ws://127.0.0.1:{port}"
        self.stop = threading.Event()
        self.messages = 0

    def run(self) -> None:
        from websockets.sync.client import connect
        deadline = time.monotonic() + 60.0
        while not self.stop.is_set() and time.monotonic() < deadline:
            try:
                with connect(self.url, max_size=2 ** 26,
                             subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"]) as ws:
                    subscribed = 0
                    while not self.stop.is_set():
                        with contextlib.suppress(TimeoutError):
                            message = ws.recv(timeout=0.5)
                            if isinstance(message, bytes):
                                self.messages += 1
                                continue
                            body = json.loads(message)
                            if body.get("op") == "advertise":
                                subs = [{"id": subscribed + i, "channelId": c["id"]}
                                        for i, c in enumerate(body["channels"])]
                                subscribed += len(subs)
                                ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                    return
            except (OSError, ConnectionClosed):
                time.sleep(0.3)


def cpu_seconds(pid: int) -> float:
    with contextlib.suppress(OSError):
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / CLK_TCK
    return 0.0


@contextlib.contextmanager
def attached_view(stack: Stack, work: Path, foxglove: bool) -> Iterator[
        tuple[subprocess.Popen[bytes], PageClient, FoxgloveClient | None, list[float]]]:
    """``jde view`` on the running stack, a page client and optionally a Foxglove client."""
    port, fox_port = free_port(), free_port()
    endpoint = stack.supervisor.specs[0].args[1]
    command = [sys.executable, "-m", "viewer.web", "--router", endpoint, "--robot", ROBOT,
               "--port", str(port)]
    if foxglove:
        command += ["--foxglove", "--foxglove-port", str(fox_port)]
    log = open(work / "view.log", "ab")  # noqa: SIM115 - closed below
    view = subprocess.Popen(command, cwd=REPO, stdout=log, stderr=subprocess.STDOUT,
                            env=dict(os.environ, PYTHONPATH=str(REPO)))
    clock = [0.0]

    def on_clock(sample) -> None:  # noqa: ANN001 - a zenoh.Sample
        with contextlib.suppress(Exception):
            clock[0] = msgpack.unpackb(sample.payload.to_bytes())["stamp"]

    subscriber = stack.session.declare_subscriber(stack.keys.clock, on_clock)
    page = PageClient(port, clock)
    fox = FoxgloveClient(fox_port) if foxglove else None
    page.start()
    if fox is not None:
        fox.start()
    try:
        if not page.connected.wait(60.0):
            raise RuntimeError("the page client could not connect to jde view")
        yield view, page, fox, clock
    finally:
        page.stop.set()
        if fox is not None:
            fox.stop.set()
        subscriber.undeclare()
        view.terminate()
        view.wait(10)
        log.close()


def latency_run(args: argparse.Namespace, work: Path, with_view: bool) -> tuple[float, float,
                                                                               int, str]:
    """(p50 ms, p99 ms, samples, note) of one fresh stack."""
    with running_stack(args.latency_rate, {"vff": list(VFF_BUSY)}, work) as stack:
        with contextlib.ExitStack() as extra:
            note = "no viewer"
            page = fox = None
            if with_view:
                _, page, fox, _ = extra.enter_context(attached_view(stack, work, args.foxglove))
            began, legs = time.monotonic(), 0
            while True:
                stats = stack.recorder.latest_stats()
                if stats is not None and stats.command_latency_samples >= args.samples:
                    break
                if time.monotonic() - began > args.budget:
                    break
                drive(stack, LEGS[legs % len(LEGS)], LEG_TIMEOUT_S)
                legs += 1
            if page is not None:
                span = max(1e-9, time.monotonic() - began)
                note = (f"page got {len(page.frames) / span:.1f} frames/s, "
                        f"{page.bytes / span / 1024:.0f} KiB/s")
                if fox is not None:
                    note += f"; Foxglove client {fox.messages / span:.0f} messages/s"
        stats = stack.recorder.latest_stats()
    if stats is None or not stats.command_latency_samples:
        raise RuntimeError("no latency samples (did VFF drive?)")
    return (stats.command_latency_p50_ms, stats.command_latency_p99_ms,
            stats.command_latency_samples, note)


def latency(args: argparse.Namespace, work: Path) -> None:
    print(f"== scan → command latency at rate {args.latency_rate:g}, VFF kept READY, "
          f"{args.samples} samples per run, without then with jde view"
          f"{' + Foxglove' if args.foxglove else ''}")
    base = latency_run(args, work, with_view=False)
    view = latency_run(args, work, with_view=True)
    for name, (p50, p99, samples, note) in (("without view", base), ("with view", view)):
        print(f"   {name:<13} p50 {p50:6.2f} ms  p99 {p99:6.2f} ms  ({samples} samples; "
              f"{note})")
    print(f"   ratio with/without: p50 {view[0] / max(base[0], 1e-9):.2f}×, "
          f"p99 {view[1] / max(base[1], 1e-9):.2f}×")


def keepup(args: argparse.Namespace, work: Path) -> None:
    rate = args.keepup_rate
    print(f"== keeping up at {rate:g}× sim rate for {args.keepup_s:g} s wall while driving, "
          f"jde view attached{' with Foxglove' if args.foxglove else ''}")
    with running_stack(rate, {}, work) as stack, attached_view(
            stack, work, args.foxglove) as (view, page, fox, clock):
        began, cpu0 = time.monotonic(), cpu_seconds(view.pid)
        legs = 0
        sim0 = clock[0]
        while time.monotonic() - began < args.keepup_s:
            drive(stack, LEGS[legs % len(LEGS)],
                  max(1.0, args.keepup_s - (time.monotonic() - began)))
            legs += 1
        span = time.monotonic() - began
        cpu = (cpu_seconds(view.pid) - cpu0) / span
        sim_rate = (clock[0] - sim0) / span
        frames = [lag for wall, lag in page.frames if wall >= began]
        fox_rate = fox.messages / span if fox is not None else 0.0
    if not frames:
        raise RuntimeError("the page client got no frame")
    lags = np.array(frames)
    print(f"   sim ran at {sim_rate:.1f}× (the stack's achieved rate); page got "
          f"{len(frames) / span:.1f} frames/s (asked {10:g})")
    print(f"   frame behind the sim clock: p50 {np.percentile(lags, 50):.3f} s sim "
          f"({np.percentile(lags, 50) / max(sim_rate, 1e-9) * 1000:.0f} ms wall), p99 "
          f"{np.percentile(lags, 99):.3f} s sim "
          f"({np.percentile(lags, 99) / max(sim_rate, 1e-9) * 1000:.0f} ms wall)")
    print(f"   jde view used {cpu:.0%} of a core"
          + (f"; Foxglove client {fox_rate:.0f} messages/s" if fox is not None else ""))


def main(argv: list[str] | None = None) -> int:
    parser = latency_parser(__doc__, samples=600, budget_option="--budget", budget_s=300.0)
    parser.add_argument("--keepup-rate", type=float, default=20.0,
                        help="sim rate of the keep-up run (default %(default)s)")
    parser.add_argument("--keepup-s", type=float, default=20.0, metavar="S",
                        help="wall seconds of the keep-up run (default %(default)s)")
    parser.add_argument("--foxglove", action="store_true",
                        help="also attach a Foxglove client to jde view --foxglove")
    parser.add_argument("--skip-latency", action="store_true")
    parser.add_argument("--skip-keepup", action="store_true")
    args = parser.parse_args(argv)
    return run_parts("view_bench", "jde-view-bench-", args, [(args.skip_latency, latency),
                                                             (args.skip_keepup, keepup)])


if __name__ == "__main__":
    sys.exit(main())
