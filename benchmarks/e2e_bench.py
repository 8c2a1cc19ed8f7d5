"""End-to-end figures of the whole multi-process stack (the runtime hosting the router, the
simulator and every navigation schema, each its own process, forked from one zygote):

1. scan → command latency: wall time from a LaserScan's publication by the simulator to the
   MotorCommand VFF computed from it reaching the simulator through the runtime's motor gate
   (measured by the simulator, read from SimStats). VFF's security rectangle is widened so it
   stays READY and drives (it has priority) while the robot shuttles along the office map's
   corridors. Target: p50 and p99 ≤ 4 × a bare Zenoh hop's through the same router, in the
   same run (printed as ratios): a hop once per laser period while the robot drives, as a
   scan travels (see benchmarks/zenoh_hop.py: on these machines a hop 1 ms apart, also
   printed, is ~3 × faster than one 100 ms apart), at the router's scheduling (the stack's
   motor path runs at a real-time priority when the machine grants it). Also split, from
   this process's own receptions, into the wait of each scan for VFF's next periodic
   iteration (its phase against the laser is set by the tick VFF was woken at, so it changes
   from run to run) and the path from the iteration's start to the gated command.
2. real-time factor: the stack restarted at increasing ``--rate``; achieved sim seconds per
   wall second while a goal is driven (from Navigation's status stamps), and whether the robot
   still arrives. Target: ≥ 20× with arrival.
3. resident memory of each process and of the whole stack (its processes and the zygote they
   are forked from), read from /proc while the robot drives in part 1: VmRSS (and the peak
   VmHWM) counts every page a process maps, shared ones in each sharer, so its sum counts
   the zygote's copy-on-write pages once per child; PSS (smaps_rollup) divides a shared page
   among its sharers, so its sum is the memory the stack really holds: the target (≤ 600 MB,
   572 MiB) is judged on the PSS sum. ``JDE_ZYGOTE=0`` measures spawned processes instead.

    python benchmarks/e2e_bench.py [--samples 1000] [--latency-rate 1] [--rates 10 20 30 50 0]
        [--rtf-param navigation:plan_timeout_s=600] [--skip-latency] [--skip-rtf] [--secure]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import socket
import statistics
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import zenoh

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.zenoh_hop import hop_alongside
from bringup import secure
from bringup.composition import PRELOAD, SCHEMAS, StackOptions, stack_specs
from jde_runtime.config.params import node_params
from jde_runtime.security.acl import OPERATOR_ROLE
from jde_runtime.security.credentials import create
from jde_runtime.transport.zenoh_session import ZenohSettings
from jde_runtime.wire.codec import MalformedMessage
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import IterationReport, MotorCommand
from operator_tools.client import connect, missing
from operator_tools.goal_follower import new_goal, put_goal
from robot_interface.messages import LaserScan
from schemas.navigation_messages import NavigationPhase, NavigationStatus
from simulator.sim_messages import SimStats
from supervisor.supervision import Supervisor

ROBOT = "bench"
MAP = "office"
LEGS = ((20.0, 3.0), (20.0, 12.25))  # m: south along the north-south corridor and back
VFF_BUSY = ["security_side_margin=1.3", "security_front_reach=1.5",
            "security_front_min_reach=1.5",  # wider than the corridors, at any speed,
            "ignore_mapped=false"]  # and the walls count (VFF drives all along)
STARTUP_S = 120.0  # s wall: first runs compile numba kernels
LEG_TIMEOUT_S = 180.0  # s wall, at most, for one goal
MEMORY_PERIOD_S = 1.0  # s wall between /proc samples
LASER_PERIOD_S = 1.0 / float(node_params("simulator")["laser_hz"])  # s: a scan's cadence
MEMORY_TARGET = 600e6  # bytes, the whole stack's PSS while driving (600 MB = 572 MiB)
MIB = 1 << 20


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class Recorder:
    """SimStats and NavigationStatus as they arrive, with their wall reception time."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self._lock = threading.Lock()
        self.stats: list[tuple[float, SimStats]] = []
        self.statuses: list[tuple[float, NavigationStatus]] = []
        self._subscribers = [
            session.declare_subscriber(keys.sim_stats, self._on(SimStats, self.stats)),
            session.declare_subscriber(keys.schema_status("navigation"),
                                       self._on(NavigationStatus, self.statuses)),
        ]

    def _on(self, cls: type, into: list) -> Callable[[zenoh.Sample], None]:
        def receive(sample: zenoh.Sample) -> None:
            try:
                message = cls.decode(sample.payload.to_bytes())
            except MalformedMessage:
                return
            with self._lock:
                into.append((time.monotonic(), message))
        return receive

    def close(self) -> None:
        for subscriber in self._subscribers:
            subscriber.undeclare()

    def latest_stats(self) -> SimStats | None:
        with self._lock:
            return self.stats[-1][1] if self.stats else None

    def of_goal(self, goal_id: int) -> list[tuple[float, NavigationStatus]]:
        with self._lock:
            return [(wall, s) for wall, s in self.statuses if s.goal_id == goal_id]


class LatencyProbe:
    """Splits scan → command latency in two, from this process's own receptions (one host,
    one wall clock): the wait of a scan for VFF's next periodic iteration (its IterationReport
    carries the iteration's start wall time) and the path from that iteration's start to the
    gated command (VFF's computation, its publication, the runtime's gate, delivery)."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self._lock = threading.Lock()
        self.scans: dict[int, float] = {}  # seq → wall s at reception
        self.iterations: list[float] = []  # VFF iteration start, wall s
        self.durations: list[float] = []  # VFF iteration wall time, s
        self.commands: list[tuple[int, float]] = []  # (seq, wall s) of gated VFF commands
        self.ungated: dict[int, float] = {}  # seq → wall s VFF's own command was heard
        self._subscribers = [
            session.declare_subscriber(keys.laser, self._on_scan),
            session.declare_subscriber(keys.schema_report("vff"), self._on_report),
            session.declare_subscriber(keys.motors, self._on_command),
            session.declare_subscriber(keys.schema_motors("vff"), self._on_ungated),
        ]

    def _on_scan(self, sample: zenoh.Sample) -> None:
        wall = time.time()
        with contextlib.suppress(MalformedMessage):
            scan = LaserScan.decode(sample.payload.to_bytes())
            with self._lock:
                self.scans[scan.seq] = wall

    def _on_report(self, sample: zenoh.Sample) -> None:
        with contextlib.suppress(MalformedMessage):
            report = IterationReport.decode(sample.payload.to_bytes())
            with self._lock:
                self.iterations.append(report.wall_time)
                self.durations.append(report.duration_s)

    def _on_ungated(self, sample: zenoh.Sample) -> None:
        wall = time.time()
        with contextlib.suppress(MalformedMessage):
            command = MotorCommand.decode(sample.payload.to_bytes())
            with self._lock:
                self.ungated.setdefault(command.seq, wall)

    def _on_command(self, sample: zenoh.Sample) -> None:
        wall = time.time()
        with contextlib.suppress(MalformedMessage):
            command = MotorCommand.decode(sample.payload.to_bytes())
            if command.source == "vff" and command.seq > 0:
                with self._lock:
                    self.commands.append((command.seq, wall))

    def close(self) -> None:
        for subscriber in self._subscribers:
            subscriber.undeclare()

    def split(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(total, wait, path, gate) in ms for every first command of a scan this process
        heard; gate: from VFF's own command to the runtime's gated one."""
        with self._lock:
            starts = np.sort(np.array(self.iterations))
            seen: set[int] = set()
            rows = []
            for seq, wall in self.commands:
                sent = self.scans.get(seq)
                if sent is None or seq in seen:
                    continue
                seen.add(seq)
                # The iteration that used the scan: the last one started before the command.
                index = int(np.searchsorted(starts, wall)) - 1
                if index >= 0 and starts[index] >= sent - 0.002:
                    rows.append((wall - sent, starts[index] - sent, wall - starts[index],
                                 wall - self.ungated.get(seq, wall)))
        table = np.array(rows).reshape(-1, 4) * 1000.0
        return table[:, 0], table[:, 1], table[:, 2], table[:, 3]


@dataclass
class Stack:
    supervisor: Supervisor
    session: zenoh.Session
    keys: Keys
    recorder: Recorder
    router: str

    def check_alive(self) -> None:
        dead = self.supervisor.newly_dead()
        if dead:
            raise RuntimeError("\n".join(self.supervisor.death_report(c) for c in dead))


@contextlib.contextmanager
def running_stack(rate: float, schema_params: dict[str, list[str]],
                  work: Path, secrets: Path | None = None) -> Iterator[Stack]:
    """The whole stack on a free loopback port (the runtime hosts the router); all stopped
    at the end. With ``secrets`` (a `jde secrets` directory) the secure stack of ``jde up
    --secrets``: every process under its role, the ACL, vouchers, signed sensor data."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    options = StackOptions(router=endpoint, robot=ROBOT, map=MAP, rate=rate,
                           schema_params=schema_params)
    log_dir = work / f"rate-{rate:g}"
    specs = stack_specs(options)
    if secrets is not None:
        specs = secure.secure_specs(specs, str(secrets))
    supervisor = Supervisor(specs, output=None, log_dir=log_dir, cwd=work,
                            preload=(PRELOAD,),
                            vouchers=secure.vouchers(specs) if secrets else None)
    supervisor.start()
    try:
        settings = secure.as_role(ZenohSettings(router=endpoint, robot=ROBOT),
                                  str(secrets) if secrets else None, OPERATOR_ROLE)
        session = connect(settings, wait_s=STARTUP_S)
        # Secure: the operator's own lane of the tree (no other role's flood starves it).
        keys = Keys(ROBOT, OPERATOR_ROLE if secrets is not None else None)
        recorder = Recorder(session, keys)
        try:
            stack = Stack(supervisor, session, keys, recorder, endpoint)
            deadline = time.monotonic() + STARTUP_S
            while absent := missing(session, stack.keys, SCHEMAS):
                stack.check_alive()
                if time.monotonic() > deadline:
                    raise RuntimeError(f"stack not up after {STARTUP_S:.0f} s: {absent}")
                time.sleep(0.3)
            yield stack
        finally:
            recorder.close()
            session.close()
    finally:
        supervisor.stop()


def drive(stack: Stack, goal: tuple[float, float], timeout: float,
          on_wait: Callable[[], None] | None = None) -> list[tuple[float, NavigationStatus]]:
    """Send ``goal`` and wait for its outcome; the goal's statuses (last = outcome, unless the
    wall ``timeout`` ran out)."""
    sent = new_goal(*goal)
    goal_id = sent.goal_id
    put_goal(stack.session, stack.keys, sent)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        statuses = stack.recorder.of_goal(goal_id)
        if statuses and NavigationPhase(statuses[-1][1].phase).done:
            return statuses
        stack.check_alive()
        if on_wait is not None:
            on_wait()
        time.sleep(0.1)
    return stack.recorder.of_goal(goal_id)


def realtime_priority(pid: int) -> int:
    """The SCHED_FIFO priority of ``pid``'s main thread, 0 under the normal policy or gone."""
    with contextlib.suppress(OSError):
        if os.sched_getscheduler(pid) == os.SCHED_FIFO:
            return os.sched_getparam(pid).sched_priority
    return 0


def memory(pid: int) -> tuple[int, int, int]:
    """(VmRSS, VmHWM, Pss) of ``pid`` in KiB, zeros when it is gone."""
    values = {"VmRSS": 0, "VmHWM": 0, "Pss": 0}
    with contextlib.suppress(OSError):
        for path in (f"/proc/{pid}/status", f"/proc/{pid}/smaps_rollup"):
            for line in Path(path).read_text().splitlines():
                key, _, rest = line.partition(":")
                if key in values:
                    values[key] = int(rest.split()[0])
    return values["VmRSS"], values["VmHWM"], values["Pss"]


def latency_and_memory(args: argparse.Namespace, work: Path) -> None:
    secrets = None
    if args.secure:
        secrets = work / "secrets"
        create(secrets)
    print(f"== scan → command latency, rate {args.latency_rate:g}, VFF kept READY "
          f"({' '.join(VFF_BUSY)}), until {args.samples} samples, "
          f"{'SECURE stack (jde up --secrets)' if secrets else 'plain loopback stack'}")
    rss: dict[str, int] = {}
    pss: dict[str, int] = {}
    last_sample = [0.0]
    with running_stack(args.latency_rate, {"vff": VFF_BUSY + args.vff_param}, work,
                       secrets) as stack:
        processes = {child.name: child.pid for child in stack.supervisor.children}
        if stack.supervisor.launcher.zygote_pid is not None:
            processes["(zygote)"] = stack.supervisor.launcher.zygote_pid
        probe = LatencyProbe(stack.session, stack.keys)
        priorities: dict[str, int] = {}

        def sample_memory() -> None:
            if time.monotonic() - last_sample[0] >= MEMORY_PERIOD_S:
                last_sample[0] = time.monotonic()
                for name, pid in processes.items():
                    resident, _peak, proportional = memory(pid)
                    rss[name] = max(rss.get(name, 0), resident)
                    pss[name] = max(pss.get(name, 0), proportional)
                    priorities[name] = max(priorities.get(name, 0), realtime_priority(pid))

        in_control: list[str] = []
        legs = arrived = 0
        began = time.monotonic()
        # The hops get the router's scheduling (the runtime hosts it), as the motor path's
        # processes do: a fair baseline, not a slower one.
        router_priority = realtime_priority(processes["runtime"])
        with hop_alongside(stack.router, args.samples, LASER_PERIOD_S,
                           router_priority, secrets) as alongside:
            while True:
                stats = stack.recorder.latest_stats()
                if stats is not None and stats.command_latency_samples >= args.samples:
                    break
                if time.monotonic() - began > args.latency_budget:
                    print(f"   (wall budget {args.latency_budget:.0f} s spent)")
                    break
                statuses = drive(stack, LEGS[legs % len(LEGS)], LEG_TIMEOUT_S, sample_memory)
                legs += 1
                arrived += bool(statuses) and statuses[-1][1].phase == "arrived"
                in_control += [s.in_control for _, s in statuses if s.phase == "driving"]
        peaks = {name: memory(pid)[1] for name, pid in processes.items()}
        probe.close()
        with hop_alongside(stack.router, 1000, 0.001, router_priority, secrets) as warm:
            pass  # measured now, the robot standing
    hop, warm_hop = alongside[0], warm[0]
    stats = stack.recorder.latest_stats()
    if stats is None or stats.command_latency_samples == 0:
        print("   no latency samples (did VFF ever drive?)")
    else:
        p99s = [s.command_latency_p99_ms for _, s in stack.recorder.stats
                if s.command_latency_samples]
        print(f"   {stats.command_latency_samples} samples over {legs} goals "
              f"({arrived} arrived): p50 {stats.command_latency_p50_ms:.2f} ms, "
              f"p99 {stats.command_latency_p99_ms:.2f} ms at the simulator (worst rolling "
              f"p99 seen {max(p99s):.2f} ms)")
    total, wait, path, gate = probe.split()
    if total.size:
        def pct(values: np.ndarray) -> str:
            return f"p50 {np.percentile(values, 50):6.2f}  p99 {np.percentile(values, 99):6.2f}"
        print(f"   split from this process's receptions ({total.size} commands), ms:")
        print(f"     scan heard → gated command heard  {pct(total)}")
        print(f"     scan waits for VFF's iteration    {pct(wait)}")
        print(f"     iteration start → gated command   {pct(path)}")
        print(f"       of which VFF's iteration        "
              f"{pct(np.array(probe.durations) * 1000.0)}")
        print(f"       of which VFF's command → gated  {pct(gate)}")
        if np.percentile(wait, 50) > 5.0:
            print("   (VFF iterates every period of sim time from the tick it was woken at, so "
                  "in this run each scan waited ~"
                  f"{np.percentile(wait, 50):.0f} ms for its next iteration)")
    held = ", ".join(f"{name} {priority}" for name, priority in priorities.items() if priority)
    print(f"   real-time priority held while driving: {held or 'none (refused or off)'}")
    if hop.size and warm_hop.size and stats is not None and stats.command_latency_samples:
        hop50, hop99 = np.percentile(hop, [50, 99])
        warm50, warm99 = np.percentile(warm_hop, [50, 99])
        print(f"   bare Zenoh hop through the same router, real-time priority "
              f"{router_priority or 'none'} as the router's, ms:")
        print(f"     one per laser period ({LASER_PERIOD_S * 1000:.0f} ms) while driving, as a "
              f"scan travels ({hop.size} puts)  p50 {hop50:.2f}  p99 {hop99:.2f}")
        print(f"     1 ms apart after driving, the machine's best case ({warm_hop.size} puts)"
              f"  p50 {warm50:.2f}  p99 {warm99:.2f}")
        # The target's figure is the simulator's own: from the scan's publication to the
        # command's reception, three hops (sim → VFF → runtime's gate → sim).
        p50, p99 = stats.command_latency_p50_ms, stats.command_latency_p99_ms
        met = p50 <= 4.0 * hop50 and p99 <= 4.0 * hop99
        print(f"   scan → command at the simulator / bare hop at the laser's cadence: "
              f"p50 ×{p50 / hop50:.1f}, p99 ×{p99 / hop99:.1f} (target ≤ ×4 both: "
              f"{'met' if met else 'NOT met'})")
        print(f"   (/ the hop 1 ms apart: p50 ×{p50 / warm50:.1f}, p99 ×{p99 / warm99:.1f})")
        if total.size:
            print(f"   (heard here, one hop less, / the hop at the laser's cadence: "
                  f"p50 ×{np.percentile(total, 50) / hop50:.1f}, "
                  f"p99 ×{np.percentile(total, 99) / hop99:.1f})")
    if in_control:
        shares = {name: in_control.count(name) / len(in_control) for name in set(in_control)}
        print("   in control while driving: " + ", ".join(
            f"{name or 'nobody'} {share:.0%}" for name, share in sorted(shares.items())))
    how = "forked from a zygote" if "(zygote)" in rss else "spawned (no zygote)"
    print(f"== resident memory while driving, processes {how}, MiB: max PSS and max VmRSS "
          "sampled, peak VmHWM")
    for name in rss:
        print(f"   {name:<16} {pss[name] / 1024:7.1f}  {rss[name] / 1024:7.1f}  "
              f"{peaks.get(name, 0) / 1024:7.1f}")
    whole = sum(pss.values()) * 1024  # bytes
    print(f"   {'whole stack':<16} {whole / MIB:7.1f}  "
          f"{sum(rss.values()) / 1024:7.1f}  {sum(peaks.values()) / 1024:7.1f}  "
          "(the VmRSS sum counts shared pages once per process)")
    print(f"   PSS sum {whole / 1e6:.0f} MB (target ≤ {MEMORY_TARGET / 1e6:.0f} MB: "
          f"{'met' if whole <= MEMORY_TARGET else 'NOT met'})")


def real_time_factor(args: argparse.Namespace, work: Path) -> None:
    overrides: dict[str, list[str]] = {}
    for item in args.rtf_param:
        schema, _, value = item.partition(":")
        overrides.setdefault(schema, []).append(value)
    print("== real-time factor while driving office (20.0, 12.5) → "
          f"{LEGS[0]} with {overrides or 'default parameters'}")
    print(f"   {'requested':>9}  {'achieved':>8}  {'sim rate (SimStats)':>19}  outcome")
    best = 0.0
    for rate in args.rates:
        with running_stack(rate, overrides, work) as stack:
            sent = time.monotonic()
            statuses = drive(stack, LEGS[0], LEG_TIMEOUT_S)
            stats = [s.rate for wall, s in stack.recorder.stats if wall >= sent]
        requested = "max" if rate == 0 else f"{rate:g}x"
        sim_rate = f"{statistics.median(stats):.1f}x" if stats else "-"
        if not statuses or statuses[-1][1].phase not in ("arrived", "failed"):
            print(f"   {requested:>9}  {'-':>8}  {sim_rate:>19}  no outcome within "
                  f"{LEG_TIMEOUT_S:.0f} s wall")
            continue
        wall, last = statuses[-1]
        # Sim time since the goal (Navigation's clock) over wall time since it was sent.
        achieved = last.elapsed_s / max(wall - sent, 1e-9)
        outcome = (last.phase if last.phase != "failed"
                   else f"failed ({last.reason}: {last.message})")
        outcome += f" after {last.elapsed_s:.1f} s sim / {wall - sent:.1f} s wall"
        if last.phase == "arrived":
            best = max(best, achieved)
        print(f"   {requested:>9}  {achieved:7.1f}x  {sim_rate:>19}  {outcome}")
    print(f"   highest real-time factor with arrival: {best:.1f}x (target >= 20x)")


def main(argv: list[str] | None = None) -> int:
    parser = latency_parser(__doc__, samples=1000, budget_option="--latency-budget",
                            budget_s=600.0)
    parser.add_argument("--rates", type=float, nargs="+", default=[10, 20, 30, 50, 0],
                        help="sim rates of the real-time-factor runs, 0 = as fast as possible")
    parser.add_argument("--vff-param", action="append", default=[], metavar="KEY=VALUE",
                        help="extra VFF override for the latency run, e.g. period=0.01")
    parser.add_argument("--rtf-param", action="append", default=[], metavar="SCHEMA:KEY=VALUE",
                        help="schema override for the real-time-factor runs, e.g. "
                             "navigation:plan_timeout_s=300")
    parser.add_argument("--skip-latency", action="store_true")
    parser.add_argument("--skip-rtf", action="store_true")
    parser.add_argument("--secure", action="store_true",
                        help="latency and memory of the secure stack (fresh credentials, "
                             "the ACL, sensor signatures; the hop through the same router)")
    args = parser.parse_args(argv)
    return run_parts("e2e_bench", "jde-e2e-", args, [(args.skip_latency, latency_and_memory),
                                                      (args.skip_rtf, real_time_factor)])


def latency_parser(doc: str, samples: int, budget_option: str,
                   budget_s: float) -> argparse.ArgumentParser:
    """The parser of a benchmark that measures the scan → command latency of a stack (this
    one, view_bench.py): samples, sim rate and wall budget of each latency run."""
    parser = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    parser.add_argument("--samples", type=int, default=samples,
                        help="latency samples per run (default %(default)s)")
    parser.add_argument("--latency-rate", type=float, default=1.0,
                        help="sim rate of the latency runs (default %(default)s = real time)")
    parser.add_argument(budget_option, type=float, default=budget_s, metavar="S",
                        help="wall seconds at most per latency run (default %(default)s)")
    return parser


def run_parts(name: str, prefix: str, args: argparse.Namespace,
              parts: list[tuple[bool, Callable[[argparse.Namespace, Path], None]]]) -> int:
    """Runs each (skipped, part) not skipped, in order, in one temporary folder; exit status 1
    with a one-line error when a part raises RuntimeError."""
    with tempfile.TemporaryDirectory(prefix=prefix) as tmp:
        try:
            for skipped, part in parts:
                if not skipped:
                    part(args, Path(tmp))
        except RuntimeError as error:
            print(f"{name}: {error}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
