"""Request/reply over Zenoh: the first valid reply to a query."""

from __future__ import annotations

from typing import TypeVar

import zenoh

from jde_runtime.wire import DropCounter, MalformedMessage, Message

M = TypeVar("M", bound=Message)


def first_valid_reply(session: zenoh.Session, key: str, message_type: type[M],
                      payload: Message | None = None, timeout: float = 2.0,
                      drops: DropCounter | None = None) -> M | None:
    """Ask ``key`` and return the first reply that decodes as ``message_type``, or None when
    none does within ``timeout`` seconds. Malformed replies are counted in ``drops``."""
    raw = payload.encode() if payload is not None else None
    for reply in session.get(key, payload=raw, timeout=timeout):
        if reply.ok is None:
            continue
        try:
            return message_type.decode(reply.ok.payload.to_bytes())
        except MalformedMessage as error:
            if drops is not None:
                drops.drop(key, str(error))
    return None
