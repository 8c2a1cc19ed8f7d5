"""jde-ctl: the operator's tool (the paper's operator used the GUI). Talks to the stack over
Zenoh only; every command takes ``--router`` / ``--robot`` (or JDE_ROUTER / JDE_ROBOT).

Exit status: 0 done (goal reached), 1 failed (with the reason on stderr), 2 bad input or no
stack, 3 ``goal --wait`` timed out (the goal stays active). Errors are one line on stderr.
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time
from collections.abc import Iterator

import zenoh

from jde_runtime.core.states import SchemaState
from jde_runtime.plumbing.process import stop_on_signals
from jde_runtime.transport.zenoh_session import (
    ZenohSettings,
    add_zenoh_arguments,
    settings_from_args,
)
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import SchemaInfo, StateChange, TreeReply
from operator_tools import client
from operator_tools.client import NAVIGATION, StackError
from operator_tools.command_line import (
    EXIT_OK,
    EXIT_TIMEOUT,
    EXIT_USAGE,
    Failure,
    OneLineParser,
    finite,
    positive,
)
from operator_tools.goal_follower import ACCEPT_WAIT_S, Feedback, GoalFollower, GoalRun, Outcome
from operator_tools.teleop import cmd_teleop
from schemas.navigation_messages import NavigationStatus, RunResult

PLAN_WAIT_S = 15.0  # s, wall: without --wait, how long to wait for the plan's verdict
SILENCE_S = 3.0  # s, wall without any status while waiting → check that Navigation lives
ASLEEP_WAIT_S = 5.0  # s, wall: Navigation asleep without ending the goal → the goal was lost
RESTART_WAIT_S = 30.0  # s, wall: how long --wait waits for a restarted Navigation / runtime
CANCEL_WAIT_S = 3.0  # s, wall: the runtime must put Navigation to sleep within this


def build_parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    add_zenoh_arguments(common, subcommand=True)
    parser = OneLineParser(
        prog="jde-ctl",
        description="Operate a running jde-nav stack (started by `jde up`) over Zenoh: send "
                    "the robot to a destination, follow it, cancel it, inspect the schema "
                    "tree, drive the intruder robot, draw the last run.",
        epilog="exit status: 0 ok/arrived, 1 failed, 2 bad input or no stack, 3 timeout")
    add_zenoh_arguments(parser)  # before or after the command: jde-ctl --router EP status
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND",
                                     parser_class=OneLineParser)
    goal = commands.add_parser("goal", parents=[common], help="send the robot to X Y",
                               description="Wake Navigation with destination X Y (world m). "
                                           "With --wait, follow the run and exit 0 on arrival, "
                                           "1 with the reason on failure, 3 on --timeout.")
    goal.add_argument("x", type=finite, metavar="X", help="destination x, m (world frame)")
    goal.add_argument("y", type=finite, metavar="Y", help="destination y, m (world frame)")
    goal.add_argument("--wait", action="store_true",
                      help="follow progress (distance left, speed, schema in control)")
    goal.add_argument("--timeout", type=positive, metavar="S",
                      help="with --wait: give up after S wall seconds (default: wait until "
                           "Navigation arrives or fails)")
    commands.add_parser("status", parents=[common], help="the live schema tree",
                        description="Print every schema known to the runtime: kind, state, "
                                    "parent, period, last iteration, iterations, whether its "
                                    "process is alive, and who owns the motors.")
    commands.add_parser("cancel", parents=[common], help="stop the current navigation",
                        description="Put Navigation (and its children) to sleep; the robot "
                                    "stops.")
    teleop = commands.add_parser(
        "teleop", parents=[common], help="drive the intruder robot from the keyboard",
        description="Drive the intruder robot: arrows or WASD change V and W, space stops, "
                    "q quits. Without a terminal, read commands from stdin, one per line: "
                    "'v M/S', 'w RAD/S', 'stop', 'wait SECONDS', 'quit'.")
    teleop.add_argument("--spawn", nargs=3, type=finite, metavar=("X", "Y", "THETA"),
                        help="first reset the simulation with the intruder at X Y THETA (the "
                             "robot keeps its pose; moving obstacles are removed)")
    trace = commands.add_parser("trace", parents=[common], help="draw the last run (Fig. 5)",
                                description="Draw the paper's Fig. 5 of Navigation's last run: "
                                            "distance field, route and where each controller "
                                            "drove.")
    trace.add_argument("--out", required=True, metavar="FILE.png", help="output image")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        settings = settings_from_args(args)
    # beyond loopback without credentials (jde_runtime.security.exposure)
    except ValueError as error:
        print(f"jde-ctl: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    command = {"goal": cmd_goal, "status": cmd_status, "cancel": cmd_cancel,
               "teleop": cmd_teleop, "trace": cmd_trace}[args.command]
    try:
        code = command(args, settings)
    except Failure as failure:
        print(f"jde-ctl {args.command}: {failure}", file=sys.stderr)
        code = failure.code
    except StackError as error:
        print(f"jde-ctl {args.command}: {error}", file=sys.stderr)
        code = EXIT_USAGE
    except ValueError as error:  # bad endpoint, robot name, goal outside the map
        print(f"jde-ctl {args.command}: {error}", file=sys.stderr)
        code = EXIT_USAGE
    except KeyboardInterrupt:
        code = 130
    return code


# --- goal -------------------------------------------------------------------------------------
def cmd_goal(args: argparse.Namespace, settings: ZenohSettings) -> int:
    keys = Keys(settings.robot, settings.user)  # (its role: its own lane of the tree)
    with client.connect(settings) as session:
        client.require_navigation(session, keys, settings.router)
        client.check_goal(args.x, args.y, client.grid(session, keys))
        with GoalFollower(session, keys) as follower:
            run = follower.send(args.x, args.y)
            progress = Progress(sys.stdout)
            first = _next_feedback(run, ACCEPT_WAIT_S + 0.5)
            outcome = run.outcome
            if first is None or outcome is None and run.status is None:
                raise Failure("no answer from Navigation")
            if run.status is None:  # it ended before any status of it (already there?)
                if not outcome.arrived:
                    raise Failure(_reason(outcome))
                print(f"arrived at ({args.x:g}, {args.y:g})")
                return EXIT_OK
            if not args.wait:
                # Past planning, a goal in an obstacle or out of reach has been refused.
                deadline = time.monotonic() + PLAN_WAIT_S
                while isinstance(first, Feedback) and first.status.phase == "planning" \
                        and time.monotonic() < deadline:
                    first = _next_feedback(run, deadline - time.monotonic()) or first
                if run.outcome is not None and not run.outcome.arrived:
                    raise Failure(_reason(run.outcome))
                assert run.status is not None
                print(f"goal {run.goal.name} accepted: {run.status.phase} towards "
                      f"({args.x:g}, {args.y:g}); follow with `jde-ctl goal ... --wait` or "
                      f"`jde-ctl status`")
                return EXIT_OK
            return _follow(session, keys, settings, run, args, progress)


def _next_feedback(run: GoalRun, wait_s: float) -> Feedback | Outcome | None:
    """The goal's next feedback or its outcome within ``wait_s`` (None: nothing came)."""
    deadline = time.monotonic() + wait_s
    while (left := deadline - time.monotonic()) > 0:
        event = run.next_event(min(left, 0.5))
        if isinstance(event, (Feedback, Outcome)):
            return event
    return None


def _follow(session: zenoh.Session, keys: Keys, settings: ZenohSettings, run: GoalRun,
            args: argparse.Namespace, progress: Progress) -> int:
    stop = stop_on_signals()
    deadline = time.monotonic() + args.timeout if args.timeout else math.inf
    down_since: float | None = None  # Navigation or the runtime went away (a restart?)
    asleep_since: float | None = None  # Navigation alive but asleep (re-woken after a restart?)
    assert run.status is not None
    status = run.status
    progress.show(status)
    while True:
        outcome = run.outcome
        if outcome is not None:
            progress.done("")
            if outcome.arrived:
                print(f"arrived at ({args.x:g}, {args.y:g}) in {outcome.elapsed_s:.1f} s "
                      "(sim time)")
                return EXIT_OK
            raise Failure(_reason(outcome))
        wait = min(SILENCE_S, deadline - time.monotonic())
        if stop.is_set():
            progress.done("")
            raise Failure("interrupted (the goal stays active: `jde-ctl cancel` stops it)",
                          130)
        if wait <= 0:
            progress.done("")
            raise Failure(f"timeout: not there after {args.timeout:g} s "
                          f"({status.distance_left:.1f} m left; the goal stays active, "
                          "`jde-ctl cancel` stops it)", EXIT_TIMEOUT)
        event = _next_feedback(run, min(wait, 0.5))
        if isinstance(event, Feedback):
            following = event.status
            if down_since is not None or asleep_since is not None:
                progress.note("navigation restarted, resuming")
                down_since = asleep_since = None
            elif status.phase == "driving" and following.phase == "planning":
                progress.note("replanning (navigation restarted or a new simulation began), "
                              "resuming")
            status = following
            progress.show(status)
            continue
        if event is not None:
            continue
        # Only a status of this goal counts as news: a silent Navigation is looked at.
        if stop.is_set() or progress.silent_for() <= SILENCE_S:
            continue
        trouble = _navigation_trouble(session, keys, settings)
        now = time.monotonic()
        if trouble == "cancelled":
            # A cancel ends the goal with a status of its own: asleep without one, the goal
            # was lost (a runtime that started again knows no goal), once the runtime had
            # time to wake a Navigation that restarted alone.
            asleep_since = asleep_since or now
            if now - asleep_since > ASLEEP_WAIT_S:
                progress.done("")
                raise Failure(f"the goal was lost: Navigation asleep for {ASLEEP_WAIT_S:g} s "
                              "without ending it (the runtime restarted: it forgets every "
                              "goal; send it again)")
        elif trouble:
            asleep_since = None
            if down_since is None:
                down_since = now
                progress.note(f"{trouble}: waiting up to {RESTART_WAIT_S:g} s for it to "
                              "come back (the goal survives a restart)")
            elif now - down_since > RESTART_WAIT_S:
                progress.done("")
                raise Failure(f"{trouble} for more than {RESTART_WAIT_S:g} s")


def _navigation_trouble(session: zenoh.Session, keys: Keys, settings: ZenohSettings) -> str:
    """What keeps Navigation silent: "cancelled", a restart under way, or "" (nothing)."""
    try:
        info = client.navigation_info(session, keys, settings.router)
    except client.StackError as error:
        return str(error).split(": ")[0]  # the cause, without the hint (an endpoint has ":" too)
    if info.state == SchemaState.SLEPT:
        return "cancelled"
    return ""


def _reason(outcome: Outcome) -> str:
    words = {"unreachable": "the destination is unreachable",
             "goal_in_obstacle": "the destination is inside an obstacle",
             "goal_outside_map": "the destination is outside the map",
             "start_in_obstacle": "the robot is inside an obstacle",
             "stuck": "the robot is stuck", "timeout": "Navigation gave up (timeout)",
             "no_map": "Navigation has no map",
             "no_pose": "Navigation has no robot pose",
             "simulator_restarted": "the simulator restarted (its world began again: the "
                                    "robot's pose and time from the start)"}
    if outcome.result is RunResult.CANCELLED:
        return "cancelled" + (f" ({outcome.message})" if outcome.message else "")
    if outcome.result is RunResult.PREEMPTED:
        return "preempted by a newer goal" + (f" ({outcome.message})" if outcome.message else "")
    text = words.get(outcome.reason, outcome.reason or outcome.message)
    detail = f" ({outcome.message})" if outcome.message and outcome.message != text else ""
    return f"{outcome.result}: {text}{detail}"


class Progress:
    """One progress line: rewritten in place on a terminal, a line a second otherwise."""

    def __init__(self, stream) -> None:  # noqa: ANN001 - any text stream
        self.stream = stream
        self.tty = stream.isatty()
        self.last_print = 0.0
        self.last_status = time.monotonic()
        self.last_phase = ""

    def silent_for(self) -> float:
        return time.monotonic() - self.last_status

    def show(self, status: NavigationStatus) -> None:
        self.last_status = time.monotonic()
        left = f"{status.distance_left:6.1f} m left" if status.distance_left >= 0 else "   ?"
        line = (f"{status.phase:<8} {left}  {status.speed:4.2f} m/s  "
                f"{status.in_control or '-':<16} t={status.elapsed_s:6.1f} s")
        now = time.monotonic()
        if self.tty:
            self.stream.write("\r" + line)
            self.stream.flush()
        elif status.phase != self.last_phase or now - self.last_print >= 1.0:
            self.stream.write(line + "\n")
            self.stream.flush()
            self.last_print = now
        self.last_phase = status.phase

    def note(self, message: str) -> None:
        """A line of its own between progress lines (e.g. a restart)."""
        self.stream.write(("\n" if self.tty else "") + message + "\n")
        self.stream.flush()

    def done(self, message: str) -> None:
        if self.tty:
            self.stream.write("\n")
        if message:
            self.stream.write(message + "\n")
        self.stream.flush()


# --- status -----------------------------------------------------------------------------------
def cmd_status(args: argparse.Namespace, settings: ZenohSettings) -> int:
    keys = Keys(settings.robot, settings.user)  # (its role: its own lane of the tree)
    with client.connect(settings) as session:
        reply = client.tree(session, keys, settings.router)
        sim = client.sim_alive(session, keys)
    print(format_tree(reply, time.time(), sim, settings.router, keys.robot))
    return EXIT_OK


def format_tree(reply: TreeReply, now: float, sim: bool, router: str, robot: str) -> str:
    """The schema tree as a table, children indented under their parent."""
    rows = [("SCHEMA", "KIND", "STATE", "PARENT", "PERIOD", "ITER", "LAST", "ITER_MS",
             "RESTARTS", "PROCESS")]
    for depth, info in _walk(reply.schemas):
        age = f"{now - info.last_iteration_wall:.1f}s ago" if info.last_iteration_wall >= 0 \
            else "never"
        rows.append(("  " * depth + info.name, info.kind.lower(), info.state,
                     info.parent or "-", f"{info.period:g}s", str(info.iterations), age,
                     f"{info.last_duration_s * 1000:.1f}", str(info.restarts),
                     "DEAD" if not info.alive else "STALE" if info.stale else "alive"))
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = [f"robot {robot!r} at {router}: simulator {'up' if sim else 'ABSENT'}, "
             f"motors: {reply.motor_owner or 'nobody'}"
             f"{' (held still: ' + reply.motors_held + ')' if reply.motors_held else ''}, "
             "dropped messages: "
             f"{reply.dropped_messages}"]
    lines += ["  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True))
              .rstrip() for row in rows]
    if not reply.schemas:
        lines.append("(no schema has announced itself yet)")
    return "\n".join(lines)


def _walk(schemas: list[SchemaInfo]) -> Iterator[tuple[int, SchemaInfo]]:
    by_parent: dict[str, list[SchemaInfo]] = {}
    names = {info.name for info in schemas}
    for info in schemas:
        parent = info.parent if info.parent in names else ""
        by_parent.setdefault(parent, []).append(info)
    seen: set[str] = set()

    def visit(parent: str, depth: int) -> Iterator[tuple[int, SchemaInfo]]:
        for info in sorted(by_parent.get(parent, []), key=lambda i: i.name):
            if info.name not in seen:
                seen.add(info.name)
                yield depth, info
                yield from visit(info.name, depth + 1)

    yield from visit("", 0)
    for info in schemas:  # a parent cycle would hide schemas: show them anyway
        if info.name not in seen:
            yield 0, info


# --- cancel -----------------------------------------------------------------------------------
def cmd_cancel(args: argparse.Namespace, settings: ZenohSettings) -> int:
    keys = Keys(settings.robot, settings.user)  # (its role: its own lane of the tree)
    with client.connect(settings) as session:
        client.require_navigation(session, keys, settings.router)
        slept = threading.Event()

        def on_state(change: StateChange) -> None:
            if change.state == SchemaState.SLEPT:
                slept.set()

        with client.subscribe(session, keys.state(NAVIGATION), StateChange, on_state):
            if client.navigation_state(session, keys, settings.router) is SchemaState.SLEPT:
                print("navigation was not running")
                return EXIT_OK
            client.cancel(session, keys)
            if not slept.wait(CANCEL_WAIT_S):
                raise Failure("the runtime did not put navigation to sleep within "
                              f"{CANCEL_WAIT_S:g} s")
    print("navigation cancelled: the robot stops")
    return EXIT_OK


# --- trace ------------------------------------------------------------------------------------
def cmd_trace(args: argparse.Namespace, settings: ZenohSettings) -> int:
    keys = Keys(settings.robot, settings.user)  # (its role: its own lane of the tree)
    with client.connect(settings) as session:
        client.require_navigation(session, keys, settings.router)
        trace = client.last_trace(session, keys)
        if trace is None:
            raise Failure("Navigation served no trace (has it run yet?)")
        occupancy = client.grid(session, keys)
    try:
        width, height = client.draw_trace(trace, args.out, occupancy)
    except OSError as error:
        raise Failure(f"cannot write {args.out}: {error.strerror}", EXIT_USAGE) from None
    except ValueError as error:
        raise Failure(str(error)) from None
    samples = len(trace.samples) // 20
    print(f"wrote {args.out} ({width}×{height} px): goal {trace.goal_id}, {trace.phase}"
          f"{' (' + trace.reason + ')' if trace.reason else ''}, {samples} pose samples")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
