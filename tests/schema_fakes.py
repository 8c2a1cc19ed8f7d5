"""A fake SchemaContext: lets the schema unit tests drive hooks by hand, without Zenoh."""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

from jde_runtime.params import apply_overrides, node_params
from jde_runtime.protocol import Keys
from jde_runtime.schema import Schema, Subscription
from jde_runtime.states import SchemaState
from jde_runtime.wire import Message


class FakeContext:
    """Records what a schema publishes, commands and requests; tests feed its inputs."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.log = logging.getLogger(f"test.{name}")
        self.keys = Keys("fake")
        self.schema_state = SchemaState.SLEPT
        self.time = 0.0
        self.holders: dict[str, Subscription[Message]] = {}
        self.replies: dict[str, Message | Callable[[], Message | None] | None] = {}
        self.queries: list[str] = []
        self.published: list[tuple[str, Message]] = []
        self.served: dict[str, Callable[[], Message | None]] = {}
        self.motors: list[tuple[float, float, float, int]] = []
        self.requests: list[tuple[str, str, dict[str, Any]]] = []
        self.children: dict[str, SchemaState] = {}

    @property
    def state(self) -> SchemaState:
        return self.schema_state

    @property
    def active(self) -> bool:
        return self.schema_state is SchemaState.ACTIVE

    def now(self) -> float:
        return self.time

    def subscribe(self, key: str, message_type: type,
                  history: int = 0) -> Subscription[Message]:
        return self.holders.setdefault(key, Subscription(history))

    def feed(self, key: str, message: Message) -> None:
        self.holders.setdefault(key, Subscription()).receive(message)

    def query(self, key: str, message_type: type, payload: Message | None = None,
              timeout: float = 2.0) -> Any:
        self.queries.append(key)
        reply = self.replies.get(key)
        return reply() if callable(reply) else reply

    def publish(self, key: str, message: Message) -> None:
        self.published.append((key, message))

    def serve(self, key: str, reply: Callable[[], Message | None]) -> None:
        self.served[key] = reply

    def command_motors(self, v: float, w: float, stamp: float = 0.0, seq: int = 0) -> bool:
        if not self.active:
            return False
        self.motors.append((v, w, stamp, seq))
        return True

    def _request(self, action: str, child: str, params: dict[str, Any]) -> bool:
        if not self.active:
            return False
        self.requests.append((action, child, params))
        return True

    def wake(self, child: str, **params: Any) -> bool:
        return self._request("wake", child, params)

    def sleep(self, child: str) -> bool:
        return self._request("sleep", child, {})

    def modulate(self, child: str, **params: Any) -> bool:
        return self._request("modulate", child, params)

    def child_state(self, child: str) -> SchemaState:
        return self.children.get(child, SchemaState.SLEPT)

    # --- helpers for tests ------------------------------------------------------------------
    def of_key(self, key: str) -> list[Message]:
        return [message for k, message in self.published if k == key]


def make_schema(cls: type[Schema], name: str, *overrides: str) -> tuple[Schema, FakeContext]:
    """``cls`` with its params.yaml section (plus ``key=value`` overrides), set up."""
    ctx = FakeContext(name)
    schema = cls(ctx, apply_overrides(node_params(cls.node), list(overrides)))
    schema.setup()
    return schema, ctx


def wake(schema: Schema, ctx: FakeContext, state: SchemaState = SchemaState.ACTIVE,
         **params: Any) -> None:
    """What the host does on a wake command: merge params, on_modulate, on_wake."""
    changed = {k: v for k, v in params.items() if schema.params.get(k) != v}
    schema.params.update(changed)
    if changed:
        schema.on_modulate(changed)
    ctx.schema_state = state
    schema.on_wake()


def modulate(schema: Schema, **params: Any) -> None:
    changed = {k: v for k, v in params.items() if schema.params.get(k) != v}
    schema.params.update(changed)
    if changed:
        schema.on_modulate(changed)


def step(schema: Schema, ctx: FakeContext, dt: float = 0.0) -> bool:
    """One host iteration (preconditions, then iterate) after advancing the clock."""
    ctx.time += dt
    holds = schema.preconditions()
    schema.iterate()
    return holds
