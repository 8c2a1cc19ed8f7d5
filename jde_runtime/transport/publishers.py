"""Declared-once publishers, one per key, that live as long as their owner's ExitStack."""

from __future__ import annotations

import contextlib

import zenoh

from jde_runtime.transport.zenoh_session import RELIABLE_DELIVERY


class Publishers:
    """``publishers[key]`` declares the publisher of ``key`` on first use (reliable, express:
    a command, state change or stimulus is neither shed nor batched) and keeps it until
    ``entities`` closes."""

    def __init__(self, session: zenoh.Session, entities: contextlib.ExitStack) -> None:
        self._session = session
        self._entities = entities
        self._declared: dict[str, zenoh.Publisher] = {}

    def __getitem__(self, key: str) -> zenoh.Publisher:
        publisher = self._declared.get(key)
        if publisher is None:
            publisher = self._declared[key] = self._entities.enter_context(
                self._session.declare_publisher(key, congestion_control=RELIABLE_DELIVERY,
                                                express=True))
        return publisher
