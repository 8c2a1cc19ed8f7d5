"""What the runtime's Zenoh callbacks (and the roll call's retry timers) hand its worker: one
small dataclass per kind of event, dispatched with ``match`` by
:class:`jde_runtime.transport.runtime_service.RuntimeService`."""

from __future__ import annotations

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


@dataclass(frozen=True)
class Stop:
    """The runtime stops: the worker returns."""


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
class Report:
    """A schema's iteration report, from the process that owns its name."""

    report: IterationReport


@dataclass(frozen=True)
class Request:
    """An activation request (wake, sleep, modulate) from the requester its key speaks for."""

    request: ActivationRequest


@dataclass(frozen=True)
class Motors:
    """A schema's motor command (lockstep: queued after the report that came before it)."""

    name: str
    command: MotorCommand
    message: Signed


@dataclass(frozen=True)
class Hello:
    """A schema process announced itself under its name."""

    hello: SchemaHello


@dataclass(frozen=True)
class SimAlive:
    """The simulator's liveliness token appeared (``alive``) or vanished."""

    alive: bool


@dataclass(frozen=True)
class TreeAsked:
    """Tree queries are parked: answer them all with one reply."""


@dataclass(frozen=True)
class ClockHeard:
    """Lockstep: a held clock, or the first of a new simulation run."""

    clock: Clock


@dataclass(frozen=True)
class Iterated:
    """Lockstep: a schema finished the iteration it was told to do."""

    done: IterationDone


RuntimeEvent = (Stop | Alive | Describe | Report | Request | Motors | Hello | SimAlive
                | TreeAsked | ClockHeard | Iterated)


def said_by(event: RuntimeEvent) -> str | None:
    """The schema (or requester) whose iteration said ``event``; None for the other events.
    Lockstep holds these back until the schema's round ends."""
    match event:
        case Report(report):
            return report.name
        case Request(request):
            return request.requester
        case Motors(name):
            return name
    return None
