"""Zenoh configuration in one place: router endpoint, mode and credentials from CLI or env.

Every process takes ``--router ENDPOINT`` (env ``JDE_ROUTER``, default
``tcp/127.0.0.1:7447``) and ``--robot NAME`` (env ``JDE_ROBOT``, default ``robot``).
Credentials come from ``JDE_ZENOH_USER`` / ``JDE_ZENOH_PASSWORD`` (user/password
authentication); a router hosted by the runtime checks them against the ``user:password``
lines of the file named by ``JDE_ZENOH_USERS`` and then enforces the role ACL. TLS files come
from ``--tls-*`` / ``JDE_TLS_*``. All of that is :mod:`jde_runtime.security.zenoh_security`.
``JDE_ZENOH_LEASE_S`` (default 3 s) bounds how long a cut-off peer counts as alive. The runtime
may host the router itself (``mode="router"``, listening on the endpoint); everybody else is a
client of it.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import threading
from dataclasses import dataclass

import zenoh

from jde_runtime.security import zenoh_security
from jde_runtime.security.credentials import process_credentials
from jde_runtime.security.exposure import check_exposure as exposure_check
from jde_runtime.security.zenoh_security import TlsFiles

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"
DEFAULT_ROBOT = "robot"
CONNECT_ATTEMPT_S = 0.5

DEFAULT_LEASE_S = 3.0
LEASE_KEEP_ALIVES = 4  # keep-alive messages per lease

RELIABLE_DELIVERY = zenoh.CongestionControl.BLOCK
"""Congestion control of every publisher: a command, a state change or a stimulus is never
shed when a queue fills up (Zenoh's default drops); the sender waits instead."""

log = logging.getLogger("jde.zenoh")


@dataclass(frozen=True)
class ZenohSettings:
    router: str = DEFAULT_ROUTER
    robot: str = DEFAULT_ROBOT
    user: str | None = None
    password: str | None = None
    users_file: str | None = None  # a hosted router's user:password dictionary
    tls: TlsFiles = TlsFiles()
    insecure: bool = False  # beyond loopback without authentication, by the user's choice


def add_zenoh_arguments(parser: argparse.ArgumentParser, *, subcommand: bool = False) -> None:
    """Add ``--router`` and ``--robot`` (with their environment defaults) to ``parser``.
    ``subcommand``: the parser of a subcommand whose main parser has them too; there they
    have no default, so they override the main parser's value only when given."""
    router = os.environ.get("JDE_ROUTER", DEFAULT_ROUTER)
    robot = os.environ.get("JDE_ROBOT", DEFAULT_ROBOT)
    parser.add_argument("--router", default=argparse.SUPPRESS if subcommand else router,
                        help="Zenoh router endpoint, e.g. tcp/10.0.0.2:7447 "
                             f"(env JDE_ROUTER; default {router})")
    parser.add_argument("--robot", default=argparse.SUPPRESS if subcommand else robot,
                        help="robot name, the namespace of every key "
                             f"(env JDE_ROBOT; default {robot})")
    parser.add_argument("--insecure", action="store_true",
                        default=argparse.SUPPRESS if subcommand
                        else os.environ.get("JDE_INSECURE") == "1",
                        help="allow a router beyond loopback without credentials, for a "
                             "network that is yours alone (env JDE_INSECURE=1)")
    zenoh_security.add_tls_arguments(parser, subcommand=subcommand)


def settings_from_args(args: argparse.Namespace, *, host_router: bool = False,
                       exposure: bool = True) -> ZenohSettings:
    """The settings of ``args`` and the environment; ValueError (jde_runtime.security.exposure)
    for a
    session beyond loopback without authentication unless --insecure (``exposure`` False:
    the caller checks it itself, knowing credentials it adds later)."""
    user, password = process_credentials()
    settings = ZenohSettings(router=args.router, robot=args.robot, user=user, password=password,
                             users_file=zenoh_security.users_file_from_env(),
                             tls=zenoh_security.tls_from(args),
                             insecure=bool(getattr(args, "insecure", False)))
    if exposure:
        authenticated = (bool(settings.users_file) if host_router
                         else bool(settings.user and settings.password))
        exposure_check(check_endpoint(settings.router), host_router=host_router,
                       authenticated=authenticated, insecure=settings.insecure)
    return settings


def lease_s() -> float:
    """The Zenoh lease (s): env ``JDE_ZENOH_LEASE_S``, default DEFAULT_LEASE_S, in [0.5, 60]."""
    text = os.environ.get("JDE_ZENOH_LEASE_S", "")
    try:
        value = float(text) if text else DEFAULT_LEASE_S
    except ValueError:
        raise ValueError(f"JDE_ZENOH_LEASE_S={text!r} is not a number of seconds") from None
    if not 0.5 <= value <= 60.0:
        raise ValueError(f"JDE_ZENOH_LEASE_S={text!r}: expected 0.5 to 60 s")
    return value


def check_endpoint(endpoint: str) -> str:
    """Return ``endpoint`` if it looks like ``proto/host:port``; else raise ValueError."""
    proto, _, address = endpoint.partition("/")
    host, _, port = address.rpartition(":")
    if proto not in ("tcp", "udp", "tls", "quic", "ws") or not host or not port.isdigit():
        raise ValueError(f"bad router endpoint {endpoint!r}: expected e.g. tcp/127.0.0.1:7447")
    return endpoint


def make_config(settings: ZenohSettings, *, host_router: bool = False,
                timeout_ms: int = int(CONNECT_ATTEMPT_S * 1000)) -> zenoh.Config:
    """A Zenoh config: a client of ``settings.router``, or the router itself."""
    endpoint = check_endpoint(settings.router)
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps("router" if host_router else "client"))
    if host_router:
        config.insert_json5("listen/endpoints", json.dumps([endpoint]))
    else:
        config.insert_json5("connect/endpoints", json.dumps([endpoint]))
        config.insert_json5("connect/timeout_ms", json.dumps(timeout_ms))
    # Multicast scouting does not cross containers or network namespaces: always connect.
    config.insert_json5("scouting/multicast/enabled", "false")
    # A cut-off peer counts as alive for one lease: seconds, not Zenoh's default 10 s.
    config.insert_json5("transport/link/tx/lease", json.dumps(int(lease_s() * 1000)))
    config.insert_json5("transport/link/tx/keep_alive", json.dumps(LEASE_KEEP_ALIVES))
    zenoh_security.apply(config, endpoint=endpoint, host_router=host_router,
                         user=settings.user, password=settings.password,
                         users_file=settings.users_file, tls=settings.tls)
    return config


def open_session(settings: ZenohSettings, *, host_router: bool = False,
                 stop: threading.Event | None = None,
                 wait_s: float | None = None) -> zenoh.Session:
    """Open a session, retrying while the router is not up yet.

    Retries until it connects, ``stop`` is set or ``wait_s`` seconds have passed (None =
    forever); raises ``ConnectionError`` in the last two cases. Processes can therefore be
    started in any order. The caller closes the session (``with`` block or ``close()``).
    """
    config_error: Exception | None = None
    waited = 0.0
    announced = False
    while True:
        try:
            session = zenoh.open(make_config(settings, host_router=host_router))
            if announced:
                log.info("connected to router %s", settings.router)
            return session
        except zenoh.ZError as error:
            config_error = error
            if host_router:
                raise ConnectionError(f"cannot host a router on {settings.router}: "
                                      f"{error}") from None
        if not announced:
            log.info("waiting for router %s ...", settings.router)
            announced = True
        waited += CONNECT_ATTEMPT_S
        if (stop is not None and stop.wait(0.05)) or (wait_s is not None and waited >= wait_s):
            raise ConnectionError(f"no Zenoh router at {settings.router} ({config_error})")
