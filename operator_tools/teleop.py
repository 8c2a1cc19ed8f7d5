"""``jde-ctl teleop``: drive the simulator's intruder robot from the keyboard (arrows / WASD in a
terminal) or from scripted lines on a pipe (``v M/S``, ``w RAD/S``, ``stop``, ``wait S``,
``quit``). The commands are republished at TELEOP_HZ: the simulator's watchdog stops a base
whose commands stop arriving."""

from __future__ import annotations

import argparse
import contextlib
import os
import select
import sys
import termios
import threading
import time
import tty

import zenoh

from jde_runtime.plumbing.process import stop_on_signals
from jde_runtime.transport.zenoh_session import ZenohSettings
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import MotorCommand
from operator_tools import client
from operator_tools.command_line import EXIT_OK, EXIT_USAGE, Failure, finite
from robot_interface.messages import Pose
from simulator.sim_messages import SimReset

TELEOP_HZ = 10.0
TELEOP_DV, TELEOP_DW = 0.1, 0.2  # m/s and rad/s per key press
TELEOP_VMAX, TELEOP_WMAX = 2.0, 3.0  # m/s, rad/s
INTRUDER_WAIT_S = 2.0  # s, wall: the intruder's pose must be heard within this

def cmd_teleop(args: argparse.Namespace, settings: ZenohSettings) -> int:
    keys = Keys(settings.robot)
    stop = stop_on_signals()
    with client.connect(settings) as session, contextlib.ExitStack() as entities:
        intruder_seen = threading.Event()
        robot_pose: list[Pose] = []
        entities.callback(client.subscribe(session, keys.intruder_pose, Pose,
                                           lambda _pose: intruder_seen.set()).undeclare)
        entities.callback(client.subscribe(session, keys.pose, Pose,
                                           lambda pose: robot_pose.__setitem__(
                                               slice(None), [pose])).undeclare)
        publisher = session.declare_publisher(keys.intruder_motors)
        entities.callback(publisher.undeclare)
        driver = Teleop(publisher)
        entities.callback(lambda: driver.set(0.0, 0.0) or driver.publish())
        if args.spawn:
            _spawn(session, keys, args.spawn, robot_pose)
        if not intruder_seen.wait(INTRUDER_WAIT_S):
            raise Failure("no intruder in the simulation: start one with `jde up "
                          "--intruder X Y THETA` or `jde-ctl teleop --spawn X Y THETA`")
        if sys.stdin.isatty():
            return driver.keyboard(stop)
        return driver.script(sys.stdin, stop)


def _spawn(session: zenoh.Session, keys: Keys, where: list[float],
           robot_pose: list[Pose]) -> None:
    deadline = time.monotonic() + 2.0
    while not robot_pose and time.monotonic() < deadline:
        time.sleep(0.05)
    if not robot_pose:
        raise Failure("no robot pose from the simulator: is it running?")
    pose = robot_pose[0]
    reply = client.reset_sim(session, keys, SimReset(pose=[pose.x, pose.y, pose.theta],
                                                     intruder=list(where)))
    if not reply.ok:
        raise Failure(f"the simulator refused the intruder: {reply.error}")


class Teleop:
    """V/W of the intruder, republished at TELEOP_HZ (the simulator's watchdog stops a base
    whose commands stop arriving)."""

    ARROWS = {"\x1b[A": "up", "\x1b[B": "down", "\x1b[C": "right", "\x1b[D": "left"}
    LETTERS = {"w": "up", "s": "down", "d": "right", "a": "left", " ": "stop", "q": "quit"}

    def __init__(self, publisher: zenoh.Publisher) -> None:
        self.publisher = publisher
        self.v = 0.0
        self.w = 0.0

    def publish(self) -> None:
        self.publisher.put(MotorCommand(v=self.v, w=self.w, source="teleop").encode())

    def set(self, v: float | None = None, w: float | None = None) -> None:
        if v is not None:
            self.v = max(-TELEOP_VMAX, min(TELEOP_VMAX, v))
        if w is not None:
            self.w = max(-TELEOP_WMAX, min(TELEOP_WMAX, w))

    def apply(self, action: str) -> bool:
        """Apply a key action; False to quit."""
        if action == "up":
            self.set(v=self.v + TELEOP_DV)
        elif action == "down":
            self.set(v=self.v - TELEOP_DV)
        elif action == "left":
            self.set(w=self.w + TELEOP_DW)
        elif action == "right":
            self.set(w=self.w - TELEOP_DW)
        elif action == "stop":
            self.set(0.0, 0.0)
        elif action == "quit":
            return False
        return True

    def keyboard(self, stop: threading.Event) -> int:
        fd = sys.stdin.fileno()
        saved = termios.tcgetattr(fd)
        print("intruder teleop: arrows/WASD change V/W, space stops, q quits")
        try:
            tty.setcbreak(fd)
            buffer = ""
            while not stop.is_set():
                ready, _, _ = select.select([fd], [], [], 1.0 / TELEOP_HZ)
                if ready:
                    buffer += os.read(fd, 16).decode(errors="ignore")
                buffer, actions = self._decode(buffer)
                if not all(self.apply(action) for action in actions):
                    break
                self.publish()
                sys.stdout.write(f"\rV {self.v:+.2f} m/s  W {self.w:+.2f} rad/s ")
                sys.stdout.flush()
        finally:
            termios.tcsetattr(fd, termios.TCSADRAIN, saved)
            print()
        return EXIT_OK

    def _decode(self, buffer: str) -> tuple[str, list[str]]:
        actions = []
        while buffer:
            if buffer.startswith("\x1b"):
                if len(buffer) < 3:
                    return buffer, actions  # the rest of the escape sequence is on its way
                actions.append(self.ARROWS.get(buffer[:3], ""))
                buffer = buffer[3:]
            else:
                actions.append(self.LETTERS.get(buffer[0].lower(), ""))
                buffer = buffer[1:]
        return buffer, actions

    def script(self, lines, stop: threading.Event) -> int:  # noqa: ANN001 - a text stream
        """Commands from a pipe, one per line; EOF stops the intruder and ends."""
        for number, raw in enumerate(lines, 1):
            words = raw.split()
            if not words or words[0].startswith("#"):
                continue
            try:
                verb = words[0].lower()
                if verb in ("v", "w") and len(words) == 2:
                    value = finite(words[1])
                    self.set(**{verb: value})
                elif verb == "stop" and len(words) == 1:
                    self.set(0.0, 0.0)
                elif verb == "wait" and len(words) == 2:
                    self._hold(finite(words[1]), stop)
                elif verb == "quit" and len(words) == 1:
                    break
                else:
                    raise argparse.ArgumentTypeError(f"unknown command {raw.strip()!r}")
            except argparse.ArgumentTypeError as error:
                raise Failure(f"stdin line {number}: {error} (expected 'v M/S', 'w RAD/S', "
                              "'stop', 'wait SECONDS' or 'quit')", EXIT_USAGE) from None
            self.publish()
            if stop.is_set():
                break
        self.set(0.0, 0.0)
        self.publish()
        return EXIT_OK

    def _hold(self, seconds: float, stop: threading.Event) -> None:
        deadline = time.monotonic() + max(0.0, seconds)
        while not stop.is_set() and time.monotonic() < deadline:
            self.publish()
            stop.wait(min(1.0 / TELEOP_HZ, max(0.0, deadline - time.monotonic())))
