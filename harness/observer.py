"""A test-side listener that records, in arrival order, every state change and every motor
command of one robot, and helpers to drive the runtime as an operator would."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import zenoh

from jde_runtime.wire.keys import OPERATOR, Keys
from jde_runtime.wire.runtime_messages import (
    ActivationRequest,
    MotorCommand,
    StateChange,
    TreeReply,
)
from operator_tools import client


@dataclass(frozen=True)
class Event:
    kind: str  # "state" or "motors"
    name: str  # schema name, or the command's source
    value: str | float  # the state, or V
    wall: float  # time.time() at reception
    reason: str = ""


class Observer:
    """``role``: the session's role in a secure stack, whose own lane of the tree it asks (a
    flood of the common key by another role cannot starve it); None on the plain stack."""

    def __init__(self, session: zenoh.Session, robot: str, role: str | None = None) -> None:
        self.session = session
        self.keys = Keys(robot, role)
        self.events: list[Event] = []
        self._lock = threading.Lock()
        # One subscriber for both streams keeps their relative order (one link, FIFO).
        self._subscriber = session.declare_subscriber(self.keys.everything, self._receive)

    def _receive(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        raw = sample.payload.to_bytes()
        if key == self.keys.motors:
            command = MotorCommand.decode(raw)
            event = Event("motors", command.source, command.v, time.time())
        elif key.startswith(f"{self.keys.prefix}/state/"):
            change = StateChange.decode(raw)
            event = Event("state", change.name, change.state, time.time(), change.reason)
        else:
            return
        with self._lock:
            self.events.append(event)

    def close(self) -> None:
        self._subscriber.undeclare()

    # --- reading ----------------------------------------------------------------------------
    def snapshot(self) -> list[Event]:
        with self._lock:
            return list(self.events)

    def states(self, name: str) -> list[str]:
        """The successive states published for ``name``, repeats collapsed."""
        sequence: list[str] = []
        for event in self.snapshot():
            if event.kind == "state" and event.name == name and (
                    not sequence or sequence[-1] != event.value):
                sequence.append(str(event.value))
        return sequence

    def state(self, name: str) -> str | None:
        states = self.states(name)
        return states[-1] if states else None

    def mark(self) -> int:
        with self._lock:
            return len(self.events)

    def since(self, mark: int) -> list[Event]:
        with self._lock:
            return list(self.events[mark:])

    # --- acting as the operator ---------------------------------------------------------------
    def request(self, target: str, action: str, **params: object) -> None:
        self.session.put(self.keys.runtime_request, ActivationRequest(
            requester=OPERATOR, target=target, action=action, params=params).encode())

    def tree(self, timeout: float = 2.0) -> TreeReply | None:
        return client.query_one(self.session, self.keys.tree, TreeReply, timeout=timeout)

    def alive_schemas(self) -> set[str]:
        tree = self.tree()
        return {s.name for s in tree.schemas if s.alive} if tree else set()
