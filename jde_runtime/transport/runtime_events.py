"""What the runtime's Zenoh callbacks (and the roll call's retry timers) hand its worker,
dispatched with ``match`` by :class:`jde_runtime.transport.runtime_service.RuntimeService`.

A message that passed its checks is its own event (its class says what it is): a schema's
:class:`IterationReport` (from the process that owns its name), an
:class:`ActivationRequest` (from the requester its key speaks for), a
:class:`SchemaHello`, and in lockstep a held (or new run's) :class:`Clock` and an
:class:`IterationDone`. What is not one message is a small dataclass, and what carries nothing
a :class:`RuntimeSignal`."""

from __future__ import annotations

import enum
from dataclasses import dataclass

from jde_runtime.security.authenticity import Signed
from jde_runtime.security.identity import SchemaHello
from jde_runtime.wire.runtime_messages import (
    ActivationRequest,
    Clock,
    IterationDone,
    IterationReport,
    MotorCommand,
)


class RuntimeSignal(enum.Enum):
    """The events that carry nothing."""

    STOP = "stop"  # the runtime stops: the worker returns
    TREE_ASKED = "tree asked"  # tree queries are parked: answer them all with one reply


@dataclass(frozen=True)
class Alive:
    """A schema's liveliness token appeared (``alive``) or vanished."""

    name: str
    alive: bool


@dataclass(frozen=True)
class Describe:
    """Ask a schema that holds a token to describe itself (again: ``attempt`` > 0)."""

    name: str
    attempt: int


@dataclass(frozen=True)
class Motors:
    """A schema's motor command (lockstep: queued after the report that came before it)."""

    name: str
    command: MotorCommand
    message: Signed


@dataclass(frozen=True)
class SimAlive:
    """The simulator's liveliness token appeared (``alive``) or vanished."""

    alive: bool


RuntimeEvent = (RuntimeSignal | Alive | Describe | Motors | SimAlive | IterationReport
                | ActivationRequest | SchemaHello | Clock | IterationDone)


def said_by(event: RuntimeEvent) -> str | None:
    """The schema (or requester) whose iteration said ``event``; None for the other events.
    Lockstep holds these back until the schema's round ends."""
    match event:
        case IterationReport(name=name) | Motors(name=name):
            return name
        case ActivationRequest(requester=requester):
            return requester
    return None
