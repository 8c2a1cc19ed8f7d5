"""Request/reply over Zenoh: the first valid reply to a query, or every one."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import TypeVar

import zenoh

from jde_runtime.wire.codec import DropCounter, MalformedMessage, Message

M = TypeVar("M", bound=Message)


def first_valid_reply(session: zenoh.Session, key: str, message_type: type[M],
                      payload: Message | None = None, timeout: float = 2.0,
                      drops: DropCounter | None = None,
                      accept: Callable[[zenoh.Reply], bool] | None = None) -> M | None:
    """Ask ``key`` and return the first reply that decodes as ``message_type``, or None when
    none does within ``timeout`` seconds. Malformed replies are counted in ``drops``. With
    ``accept``, every reply is considered as it arrives (no consolidation) and only those it
    accepts count (e.g. from the process that owns the service: jde_runtime.security.identity)."""
    raw = payload.encode() if payload is not None else None
    options = {"consolidation": zenoh.ConsolidationMode.NONE} if accept is not None else {}
    for reply in session.get(key, payload=raw, timeout=timeout, **options):
        if reply.ok is None or (accept is not None and not accept(reply)):
            continue
        try:
            return message_type.decode(reply.ok.payload.to_bytes())
        except MalformedMessage as error:
            if drops is not None:
                drops.drop(key, str(error))
    return None


def valid_replies(session: zenoh.Session, key: str, message_type: type[M], timeout: float,
                  drops: DropCounter | None = None) -> Iterator[tuple[zenoh.Reply, M]]:
    """Ask ``key`` and yield (reply, message) for every reply within ``timeout`` seconds that
    decodes as ``message_type``, as it arrives: no consolidation, so a second process answering
    on the same key is heard too (the reply tells which session sent it). Malformed replies are
    counted in ``drops``."""
    for reply in session.get(key, timeout=timeout, consolidation=zenoh.ConsolidationMode.NONE):
        if reply.ok is None:
            continue
        try:
            message = message_type.decode(reply.ok.payload.to_bytes())
        except MalformedMessage as error:
            if drops is not None:
                drops.drop(key, str(error))
            continue
        yield reply, message
