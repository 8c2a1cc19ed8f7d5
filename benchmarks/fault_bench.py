"""Fault benchmark: remote office goals, each with a random SIGKILL of a random process of the
stack (a schema, the simulator, the runtime, which hosts the router, or the zygote, the fork
server) at a random moment, on one ``jde up`` stack that supervises and restarts them.

Per run it prints whether the goal arrived, the collisions, the recovery time (the kill →
the restarted process back *and* the robot driving again at > 0.2 m/s; for a kill that does
not stop the robot, the restart time; for the zygote, the new zygote ready), the restarts of
processes that were not killed (none: a death costs only that process) and, when VFF was
killed, the largest speed while it was down (after the braking time). The expected outcome
of a run is arrival, except when the simulator was killed: its world began again, and the
goal must fail with reason ``simulator_restarted`` rather than arrive teleported. Targets
(issues 8, 22): every run with its expected outcome, 0 collisions, 0 collateral restarts, the
robot never moving while VFF is dead, recovery p50 ≤ 2 s wall at rate 1.

Then ``--kill-all-runs`` runs (default 1) SIGKILL every process of the stack but the
supervisor (the nine and the zygote) during a ``jde-ctl goal --wait --timeout 240``: the goal
may be lost, but jde-ctl must exit with a reason before its timeout (exit status not 3).

    python benchmarks/fault_bench.py [--runs 20] [--rate 1] [--seed 1] [--baseline-runs N]
        [--kill-all-runs 1]

``--baseline-runs N`` adds N runs on a second stack whose processes are spawned rather than
forked from the zygote (``JDE_ZYGOTE=0``), and the ratio of the recovery p50s.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import statistics
import subprocess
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
from jde_runtime.transport.zenoh_session import ZenohSettings, make_config
from jde_runtime.wire.keys import Keys
from operator_tools import client as operator
from robot_interface.messages import Pose
from schemas import SCHEMAS

START = (2.0, 12.25, 0.0)
GOAL = (37.0, 3.0)  # lab E2: corridor, north-south corridor, E1, E2 (about 50 m)
VICTIMS = (*SCHEMAS, "sim", "runtime", "zygote")  # every process of the stack
CTL_TIMEOUT_S = 240.0  # s wall: jde-ctl goal --wait --timeout in the kill-all runs
BRAKING_S = 0.8  # s sim: from 1.8 m/s at 2.5 m/s², with margin
DRIVING_V = 0.2  # m/s
DELIVERY_S = 0.1  # s wall: a pose may arrive this much after a state change it follows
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


def speed_while_held(samples: list[tuple[float, Pose]], killed: float, woken: float,
                     rate: float) -> float:
    """The largest speed while VFF was down, once braked: within the runtime's hold, and of
    any pose a driver commanded before VFF was woken again (``woken``, wall s).

    The hold is judged on the poses' own sim stamps, not on when this process received them
    (on a loaded machine a pose from before the kill can arrive a second late): from the
    first pose the runtime's stop was applied to, plus the braking time, to the first pose a
    driver commanded again. A robot never held is judged on reception times instead, from
    ``killed`` plus the braking time to ``woken``."""
    first = next((i for i, (_, pose) in enumerate(samples) if pose.controller not in DRIVERS),
                 None)
    if first is None:
        return max((abs(p.v) for w, p in samples if killed + BRAKING_S / rate <= w < woken),
                   default=0.0)
    rest = samples[first:]
    again = next((i for i, (_, pose) in enumerate(rest) if pose.controller in DRIVERS),
                 len(rest))
    braked = rest[0][1].stamp + BRAKING_S
    held = [pose for _, pose in rest[:again] if pose.stamp >= braked]
    early = [pose for wall, pose in rest[again:] if wall < woken - DELIVERY_S]
    return max((abs(pose.v) for pose in held + early), default=0.0)


def kill(pid: int) -> bool:
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        return False
    return True


def one_run(up: Up, client: StackClient, observer: Observer, poses: Poses,
            rng: random.Random, rate: float, restarts: dict[str, int]) -> dict:
    client.reset(START)
    goal_id = client.send_goal(*GOAL)
    victim = rng.choice(VICTIMS if up.zygote_pids() else VICTIMS[:-1])  # spawned: no zygote
    delay = rng.uniform(2.0, 30.0) / rate  # s wall into the run (the run lasts ~45 s sim)
    time.sleep(delay)
    mark = observer.mark()
    zygotes = len(up.zygote_pids())
    pid = up.zygote_pids()[-1] if victim == "zygote" else up.current_pids()[victim]
    restarted_before = up.restart_count()
    killed = time.time()
    signal_sent = kill(pid)
    if victim == "zygote":
        up.wait_zygote(zygotes + 1, timeout=120.0)
    else:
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
        vff_speed = speed_while_held(poses.after(killed), killed,
                                     min(woken) if woken else back, rate)
    collisions = len(client.collisions)
    client.collisions.clear()
    collateral = up.restart_count() - restarted_before - (victim != "zygote")
    expected = (phase, reason) == (("failed", "simulator_restarted") if victim == "sim"
                                   else ("arrived", ""))
    return dict(victim=victim, at_s=round(delay, 1), killed=signal_sent, phase=phase,
                reason=reason, expected=expected, collisions=collisions,
                collateral_restarts=collateral, recovery_s=round(recovery, 2),
                vff_down_max_speed=vff_speed)


def kill_all_run(up: Up, client: StackClient, rate: float, restarts: dict[str, int]) -> dict:
    """SIGKILL every process but the supervisor during ``jde-ctl goal --wait``: how jde-ctl
    ends (its exit status and reason) and how long after the kill."""
    client.reset(START)
    env = dict(os.environ, JDE_ROUTER=up.router, JDE_ROBOT=up.robot, PYTHONPATH=str(REPO))
    ctl = subprocess.Popen(
        [sys.executable, "-m", "operator_tools.ctl", "goal", str(GOAL[0]), str(GOAL[1]), "--wait",
         "--timeout", str(CTL_TIMEOUT_S)], env=env, stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, text=True)
    time.sleep(10.0 / rate)  # driving by then
    zygotes = len(up.zygote_pids())
    pids = up.current_pids()
    killed = time.time()
    for pid in [up.zygote_pids()[-1], *pids.values()]:
        kill(pid)
    for name in pids:
        restarts[name] += 1
        up.wait_restart(name, restarts[name], timeout=120.0)
    up.wait_zygote(zygotes + 1, timeout=120.0)
    back = time.time()
    try:
        _, err = ctl.communicate(timeout=CTL_TIMEOUT_S + 60.0)
    except subprocess.TimeoutExpired:
        ctl.kill()
        _, err = ctl.communicate()
    ended = time.time()
    client.collisions.clear()
    said = [line for line in err.splitlines() if line.strip()]
    # Arrived (0), or failed with a reason (1): anything but hanging to its timeout (3).
    expected = ctl.returncode == 0 or (ctl.returncode == 1 and bool(said))
    return dict(victim="everything", ctl_exit=ctl.returncode, ctl_said=said[-1] if said else "",
                stack_back_s=round(back - killed, 2),
                ctl_ended_after_kill_s=round(ended - killed, 1), expected=expected)


def runs_on_one_stack(runs: int, rate: float, rng: random.Random, env: dict[str, str],
                      kill_all_runs: int = 0) -> tuple[list[dict], list[dict]]:
    """``runs`` killed runs then ``kill_all_runs`` runs that kill everything but the
    supervisor, on one fresh ``jde up`` stack started with ``env`` added."""
    records: list[dict] = []
    everything: list[dict] = []
    with tempfile.TemporaryDirectory() as scratch:
        up = Up(Path(scratch), "faults", map_name="office", rate=rate, env=env)
        try:
            up.wait_ready()
            keys = Keys("faults")
            with zenoh.open(make_config(ZenohSettings(router=up.router))) as session, \
                    StackClient(session, "faults") as client:
                observer = Observer(session, "faults")
                poses = Poses(session, keys)
                client.wait_ready()
                restarts = dict.fromkeys(VICTIMS, 0)
                for index in range(runs):
                    record = one_run(up, client, observer, poses, rng, rate, restarts)
                    records.append(record)
                    print(f"run {index + 1:2d}: {record}", flush=True)
                    time.sleep(2.0)  # let the restarted process settle before the next
                for index in range(kill_all_runs):
                    record = kill_all_run(up, client, rate, restarts)
                    everything.append(record)
                    print(f"kill-all run {index + 1}: {record}", flush=True)
                    time.sleep(5.0)
        finally:
            up.kill_everything()
    return records, everything


def summary(records: list[dict], how: str) -> float:
    """Print the figures of ``records``; returns the recovery p50 (s)."""
    arrived = sum(r["phase"] == "arrived" for r in records)
    restarted = sum(r["reason"] == "simulator_restarted" for r in records)
    expected = sum(r["expected"] for r in records)
    collisions = sum(r["collisions"] for r in records)
    collateral = sum(r["collateral_restarts"] for r in records)
    recoveries = [r["recovery_s"] for r in records]
    vff = [r["vff_down_max_speed"] for r in records if r["vff_down_max_speed"] is not None]
    p50 = statistics.median(recoveries)
    print(f"{how}: {len(records)} runs, expected outcome {expected}/{len(records)} (arrived "
          f"{arrived}, ended 'simulator_restarted' {restarted}), collisions {collisions}, "
          f"restarts of processes not killed {collateral}")
    print(f"  recovery: p50 {p50:.2f} s, max {max(recoveries):.2f} s "
          "(kill → process back and the robot driving again)")
    by_victim = {v: [r["recovery_s"] for r in records if r["victim"] == v] for v in VICTIMS}
    print("  recovery p50 by victim: " + ", ".join(
        f"{v} {statistics.median(rs):.2f} s (n={len(rs)})" for v, rs in by_victim.items() if rs))
    if vff:
        print(f"  largest speed while VFF was down (after braking): {max(vff):.3f} m/s "
              f"over {len(vff)} VFF kills")
    return p50


def kill_all_summary(records: list[dict]) -> None:
    for record in records:
        verdict = "a reason before its timeout" if record["expected"] else "NOT as expected"
        print(f"  kill everything but the supervisor: stack back in {record['stack_back_s']} "
              f"s; jde-ctl exit {record['ctl_exit']} {record['ctl_ended_after_kill_s']} s "
              f"after the kill ({verdict}): {record['ctl_said']}")


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0].replace("\n", " "),
        epilog="The load of the machine (os.getloadavg) is printed with the figures.")
    parser.add_argument("--runs", type=int, default=20,
                        help="killed runs on the stack as configured (default %(default)s)")
    parser.add_argument("--rate", type=float, default=1.0,
                        help="simulation rate, 1 = real time (default %(default)s)")
    parser.add_argument("--seed", type=int, default=1,
                        help="seed of the victims and moments (default %(default)s)")
    parser.add_argument("--baseline-runs", type=int, default=0, metavar="N",
                        help="then N runs on a second stack whose processes are spawned, not "
                             "forked from the zygote (JDE_ZYGOTE=0), for the ratio of the "
                             "recovery p50s (default %(default)s: none)")
    parser.add_argument("--kill-all-runs", type=int, default=1, metavar="N",
                        help="then N runs killing every process but the supervisor during "
                             "`jde-ctl goal --wait` (default %(default)s)")
    args = parser.parse_args()
    if args.runs < 1 or args.baseline_runs < 0 or args.kill_all_runs < 0 or not args.rate > 0:
        parser.error("--runs must be >= 1, --baseline-runs and --kill-all-runs >= 0 and "
                     "--rate > 0")
    rng = random.Random(args.seed)
    print("load average at the start " + " ".join(f"{v:.1f}" for v in os.getloadavg()),
          flush=True)
    records, everything = runs_on_one_stack(args.runs, args.rate, rng, {}, args.kill_all_runs)
    baseline = (runs_on_one_stack(args.baseline_runs, args.rate, rng, {"JDE_ZYGOTE": "0"})[0]
                if args.baseline_runs else [])
    load = " ".join(f"{value:.1f}" for value in os.getloadavg())
    print(f"\nrate {args.rate:g}, seed {args.seed}, load average at the end {load} "
          f"on {os.cpu_count()} cores")
    zygote = os.environ.get("JDE_ZYGOTE", "1") != "0"
    p50 = summary(records, "as configured" + ("" if zygote else " (JDE_ZYGOTE=0)"))
    if baseline:
        spawned = summary(baseline, "baseline, processes spawned (JDE_ZYGOTE=0)")
        print(f"recovery p50 / baseline p50: {p50 / spawned:.2f} (target: p50 <= 2 s)")
    kill_all_summary(everything)
    records += baseline
    good = all(r["expected"] and not r.get("collateral_restarts") for r in records + everything)
    return 0 if good and sum(r["collisions"] for r in records) == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
