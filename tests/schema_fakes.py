"""A fake host for the schema unit tests: the framework's own lifecycle
(:class:`~jde_runtime.core.lifecycle.HostedSchema`, as on the Zenoh host and in the in-process
loop), with a transport that records what the schema publishes, commands and requests, and
inputs the tests feed by hand."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from jde_runtime.config.params import apply_overrides, modulation_merger, node_params
from jde_runtime.core.lifecycle import HostedSchema
from jde_runtime.core.schema import Schema, Subscription
from jde_runtime.core.states import SchemaState
from jde_runtime.wire.codec import Message
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import IterationReport, MotorCommand


class FakeContext(HostedSchema):
    """Records what a schema publishes, commands and requests; tests feed its inputs."""

    def __init__(self, schema_type: type[Schema], name: str, params: dict[str, Any]) -> None:
        self.keys = Keys("fake")
        self.time = 0.0
        self.holders: dict[str, Subscription[Message]] = {}
        self.replies: dict[str, Message | Callable[[], Message | None] | None] = {}
        self.queries: list[str] = []
        self.iterates_on: set[str] = set()  # keys subscribed with iterate_on_arrival
        self.published: list[tuple[str, Message]] = []
        self.served: dict[str, Callable[[], Message | None]] = {}
        self.motors: list[tuple[float, float, float, int]] = []
        self.requests: list[tuple[str, str, dict[str, Any]]] = []
        self.reports: list[IterationReport] = []
        self.children: dict[str, SchemaState] = {}
        super().__init__(schema_type, name, params,
                         modulation_merger(schema_type.node or name))

    # --- SchemaContext: the transport side ---------------------------------------------------
    def now(self) -> float:
        return self.time

    def subscribe(self, key: str, message_type: type, history: int = 0,
                  iterate_on_arrival: bool = False) -> Subscription[Message]:
        if iterate_on_arrival:
            self.iterates_on.add(key)
        return self.holders.setdefault(key, Subscription(history))

    def query(self, key: str, message_type: type, payload: Message | None = None,
              timeout: float = 2.0) -> Any:
        self.queries.append(key)
        reply = self.replies.get(key)
        return reply() if callable(reply) else reply

    def publish(self, key: str, message: Message) -> None:
        self.published.append((key, message))

    def serve(self, key: str, reply: Callable[[], Message | None]) -> None:
        self.served[key] = reply

    def child_state(self, child: str) -> SchemaState:
        return self.children.get(child, SchemaState.SLEPT)

    def send_motors(self, command: MotorCommand) -> None:
        self.motors.append((command.v, command.w, command.stamp, command.seq))

    def send_request(self, child: str, action: str, params: dict[str, Any]) -> None:
        self.requests.append((action, child, params))

    def send_report(self, report: IterationReport) -> None:
        self.reports.append(report)

    # --- helpers for tests ------------------------------------------------------------------
    def feed(self, key: str, message: Message) -> None:
        self.holders.setdefault(key, Subscription()).receive(message)

    def of_key(self, key: str) -> list[Message]:
        return [message for k, message in self.published if k == key]


def make_schema(cls: type[Schema], name: str, *overrides: str) -> tuple[Schema, FakeContext]:
    """``cls`` with its parameters (plus ``key=value`` overrides), set up."""
    ctx = FakeContext(cls, name, apply_overrides(node_params(cls.node), list(overrides),
                                                 node=cls.node))
    ctx.setup()
    return ctx.schema, ctx


def wake(schema: Schema, ctx: FakeContext, state: SchemaState = SchemaState.ACTIVE,
         **params: Any) -> None:
    """A wake command from the runtime, applied by the framework's lifecycle: params merged,
    on_modulate, on_wake, on_state."""
    ctx.command(state, params)


def modulate(schema: Schema, **params: Any) -> None:
    """A modulation command: the state stays, the parameters change."""
    ctx = schema.ctx
    assert isinstance(ctx, FakeContext)
    ctx.command(ctx.state, params)


def step(schema: Schema, ctx: FakeContext, dt: float = 0.0) -> bool:
    """One iteration (preconditions, report, iterate) after advancing the clock by ``dt``;
    returns the preconditions."""
    ctx.time += dt
    return ctx.iterate_now(ctx.time)
