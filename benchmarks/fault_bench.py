"""Fault benchmark: remote office goals, each with a random SIGKILL of a random process of the
stack (a schema, the simulator or the runtime, which hosts the router) at a random moment,
on one ``jde up`` stack that supervises and restarts them.

Per run it prints whether the goal arrived, the collisions, the recovery time (the kill →
the restarted process back *and* the robot driving again at > 0.2 m/s; for a kill that does
not stop the robot, the restart time) and, when VFF was killed, the largest speed while it
was down (after the braking time). Targets (issue 8): every run arrived, 0 collisions, the
robot never moving while VFF is dead, recovery p50 ≤ 2 s wall at rate 1.

    python benchmarks/fault_bench.py [--runs 20] [--rate 1] [--seed 1]
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import zenoh

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from harness.observer import Observer
from harness.stack import StackClient, StackTimeout
from harness.up_process import Up
from jde_runtime.protocol import Keys, Pose
from jde_runtime.zenoh_session import ZenohSettings, make_config
from schemas import SCHEMAS
from services import client as operator

START = (2.0, 12.25, 0.0)
GOAL = (37.0, 3.0)  # lab E2: corridor, north-south corridor, E1, E2 (about 50 m)
VICTIMS = (*SCHEMAS, "sim", "runtime")  # every process of the stack
BRAKING_S = 0.8  # s sim: from 1.8 m/s at 2.5 m/s², with margin
DRIVING_V = 0.2  # m/s
DRIVERS = ("follow-gradient", "vff")


class Poses:
    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self.samples: list[tuple[float, Pose]] = []
        self._lock = threading.Lock()
        operator.subscribe(session, keys.pose, Pose, self._add)

    def _add(self, pose: Pose) -> None:
        with self._lock:
            self.samples.append((time.time(), pose))

    def after(self, wall: float) -> list[tuple[float, Pose]]:
        with self._lock:
            return [(w, p) for w, p in self.samples if w >= wall]


def recovered_at(samples: list[tuple[float, Pose]], back: float) -> float:
    """Wall time the robot drove again under a driver after the kill interrupted driving
    (a pose applied someone else's command: the runtime's stop, or a new simulation's
    nobody), else when the process was back."""
    interrupted = False
    for wall, pose in samples:
        driving = pose.controller in DRIVERS
        if not driving:
            interrupted = True
        elif interrupted and abs(pose.v) > DRIVING_V:
            return max(wall, back)
    return back


def one_run(up: Up, client: StackClient, observer: Observer, poses: Poses,
            rng: random.Random, rate: float, restarts: dict[str, int]) -> dict:
    client.reset(START)
    goal_id = client.send_goal(*GOAL)
    victim = rng.choice(VICTIMS)
    delay = rng.uniform(2.0, 30.0) / rate  # s wall into the run (the run lasts ~45 s sim)
    time.sleep(delay)
    mark = observer.mark()
    pid = up.current_pids()[victim]
    killed = time.time()
    signal_sent = True
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        signal_sent = False
    restarts[victim] += 1
    up.wait_restart(victim, restarts[victim], timeout=60.0)
    back = time.time()
    try:
        status = client.wait_outcome(goal_id, 300.0 / rate + 60.0)
        phase, reason = status.phase, status.reason
    except StackTimeout:
        phase, reason = "timeout", ""
    recovery = recovered_at(poses.after(killed), back) - killed
    vff_speed = None
    if victim == "vff":
        woken = [e.wall for e in observer.since(mark)
                 if e.kind == "state" and e.name == "vff" and e.value != "SLEPT"
                 and e.wall > killed]
        end = min(woken) if woken else back
        held = [abs(p.v) for w, p in poses.after(killed + BRAKING_S / rate) if w < end]
        vff_speed = max(held, default=0.0)
    collisions = len(client.collisions)
    client.collisions.clear()
    return dict(victim=victim, at_s=round(delay, 1), killed=signal_sent, phase=phase,
                reason=reason, collisions=collisions, recovery_s=round(recovery, 2),
                vff_down_max_speed=vff_speed)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--rate", type=float, default=1.0)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    with tempfile.TemporaryDirectory() as scratch:
        up = Up(Path(scratch), "faults", map_name="office", rate=args.rate)
        try:
            up.wait_ready()
            keys = Keys("faults")
            with zenoh.open(make_config(ZenohSettings(router=up.router))) as session, \
                    StackClient(session, "faults") as client:
                observer = Observer(session, "faults")
                poses = Poses(session, keys)
                client.wait_ready()
                restarts = dict.fromkeys(VICTIMS, 0)
                records = []
                for index in range(args.runs):
                    record = one_run(up, client, observer, poses, rng, args.rate, restarts)
                    records.append(record)
                    print(f"run {index + 1:2d}: {record}", flush=True)
                    time.sleep(2.0)  # let the restarted process settle before the next
        finally:
            up.kill_everything()
    arrived = sum(r["phase"] == "arrived" for r in records)
    collisions = sum(r["collisions"] for r in records)
    recoveries = [r["recovery_s"] for r in records]
    vff = [r["vff_down_max_speed"] for r in records if r["vff_down_max_speed"] is not None]
    print(f"\nrate {args.rate:g}, {len(records)} runs, seed {args.seed}")
    print(f"arrived {arrived}/{len(records)}, collisions {collisions}")
    print(f"recovery: p50 {statistics.median(recoveries):.2f} s, max {max(recoveries):.2f} s "
          "(kill → process back and the robot driving again)")
    by_victim = {v: [r["recovery_s"] for r in records if r["victim"] == v] for v in VICTIMS}
    print("by victim: " + ", ".join(f"{v} {statistics.median(rs):.2f} s (n={len(rs)})"
                                   for v, rs in by_victim.items() if rs))
    if vff:
        print(f"largest speed while VFF was down (after braking): {max(vff):.3f} m/s "
              f"over {len(vff)} VFF kills")
    return 0 if arrived == len(records) and collisions == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
