"""The security part of every Zenoh configuration: credentials, the router's users and ACL,
the message size limit and TLS.

Sources (each program's environment, or the flags of :func:`add_tls_arguments`):

* ``JDE_ZENOH_USER`` / ``JDE_ZENOH_PASSWORD``: this process's role and password;
* a router's users: ``JDE_ZENOH_USERS`` (a ``user:password`` file, mode 0600; never the
  passwords themselves in an environment). A router with users also enforces the ACL of
  :mod:`jde_runtime.security.acl` for exactly those usernames (deny by default);
* TLS (``tls/HOST:PORT`` endpoints): ``JDE_TLS_CA`` (the CA that signed the router's
  certificate; a router with ``JDE_TLS_MTLS=1`` also checks clients against it),
  ``JDE_TLS_CERT`` / ``JDE_TLS_KEY`` (the router's certificate and key; a client's for mutual
  TLS). Each also exists as ``*_DATA`` (base64 of the PEM file), handed to Zenoh as is.
"""

from __future__ import annotations

import argparse
import base64
import binascii
import json
import os
from dataclasses import dataclass

import zenoh

from jde_runtime.security import acl
from jde_runtime.security.credentials import check_private, parse_users
from jde_runtime.transport import limits
from jde_runtime.wire.keys import Keys


@dataclass(frozen=True)
class TlsFiles:
    """Paths of the PEM files, or their base64 (``*_data``, from ``JDE_TLS_*_DATA``)."""

    ca: str | None = None
    cert: str | None = None
    key: str | None = None
    mtls: bool = False
    ca_data: str | None = None
    cert_data: str | None = None
    key_data: str | None = None

    @property
    def has_ca(self) -> bool:
        return bool(self.ca or self.ca_data)

    @property
    def has_identity(self) -> bool:
        return bool((self.cert or self.cert_data) and (self.key or self.key_data))


def add_tls_arguments(parser: argparse.ArgumentParser, *, subcommand: bool = False) -> None:
    """``--tls-ca``, ``--tls-cert``, ``--tls-key`` (defaults from JDE_TLS_*)."""
    for flag, env, text in (("--tls-ca", "JDE_TLS_CA", "CA certificate (PEM) for tls/ links"),
                            ("--tls-cert", "JDE_TLS_CERT", "certificate (PEM): a router's, or "
                                                           "a client's for mutual TLS"),
                            ("--tls-key", "JDE_TLS_KEY", "private key (PEM, mode 0600) of "
                                                         "--tls-cert")):
        parser.add_argument(flag, metavar="FILE",
                            default=argparse.SUPPRESS if subcommand else os.environ.get(env),
                            help=f"{text} (env {env})")


def tls_from(args: argparse.Namespace | None = None) -> TlsFiles:
    """TLS files from the flags (when parsed) or the environment."""
    def pick(attribute: str, env: str) -> str | None:
        value = getattr(args, attribute, None) if args is not None else None
        return value or os.environ.get(env) or None

    return TlsFiles(ca=pick("tls_ca", "JDE_TLS_CA"), cert=pick("tls_cert", "JDE_TLS_CERT"),
                    key=pick("tls_key", "JDE_TLS_KEY"),
                    mtls=os.environ.get("JDE_TLS_MTLS", "").lower() in ("1", "true", "yes"),
                    ca_data=_base64_env("JDE_TLS_CA_DATA"),
                    cert_data=_base64_env("JDE_TLS_CERT_DATA"),
                    key_data=_base64_env("JDE_TLS_KEY_DATA"))


def users_file_from_env() -> str | None:
    """The router's users file (JDE_ZENOH_USERS), if any."""
    return os.environ.get("JDE_ZENOH_USERS") or None


def apply(config: zenoh.Config, *, endpoint: str, host_router: bool, user: str | None,
          password: str | None, users_file: str | None, tls: TlsFiles) -> None:
    """Add credentials, users + ACL (a router), the size limit and TLS to ``config``."""
    if user and password:
        config.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
        config.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
    if host_router and users_file:
        if not os.path.isfile(users_file):
            raise ValueError(f"JDE_ZENOH_USERS names no file: {users_file}")
        path = check_private(users_file, "users file")
        users = parse_users(path.read_text(), str(path))
        config.insert_json5("transport/auth/usrpwd/dictionary_file",
                            json.dumps(str(path.resolve())))
        config.insert_json5("access_control", json.dumps(acl.access_control(users)))
    # A message larger than the largest supported field is dropped by the receiving link
    # (before it is reassembled in memory), on the router as on every client.
    config.insert_json5("transport/link/rx/max_message_size", str(acl.MAX_MESSAGE_BYTES))
    if host_router:  # per key, smaller: only fields, traces, the map and the tree are big
        config.insert_json5("low_pass_filter", json.dumps(limits.size_limits(Keys.any_robot())))
    if endpoint.startswith("tls/"):
        _apply_tls(config, host_router, tls)


def _apply_tls(config: zenoh.Config, host_router: bool, tls: TlsFiles) -> None:
    base = "transport/link/tls/"
    if tls.key:
        check_private(tls.key, "TLS private key")
    for path in (tls.ca, tls.cert, tls.key):
        if path and not os.path.isfile(path):
            raise ValueError(f"no TLS file {path}")

    def put(option: str, path: str | None, data: str | None) -> None:
        if path:
            config.insert_json5(base + option, json.dumps(os.path.abspath(path)))
        elif data:
            config.insert_json5(base + option + "_base64", json.dumps(data))

    if host_router:
        if not tls.has_identity:
            raise ValueError("a tls/ router needs a certificate and key "
                             "(--tls-cert/--tls-key or JDE_TLS_CERT/JDE_TLS_KEY)")
        put("listen_certificate", tls.cert, tls.cert_data)
        put("listen_private_key", tls.key, tls.key_data)
        if tls.mtls:
            if not tls.has_ca:
                raise ValueError("JDE_TLS_MTLS needs the CA that signed the clients (JDE_TLS_CA)")
            config.insert_json5(base + "enable_mtls", "true")
    else:
        if not tls.has_ca:
            raise ValueError("a tls/ endpoint needs the CA of the router's certificate "
                             "(--tls-ca or JDE_TLS_CA)")
        if tls.has_identity:  # mutual TLS: this client shows its own certificate
            put("connect_certificate", tls.cert, tls.cert_data)
            put("connect_private_key", tls.key, tls.key_data)
            config.insert_json5(base + "enable_mtls", "true")
    put("root_ca_certificate", tls.ca, tls.ca_data)


def _base64_env(env: str) -> str | None:
    data = os.environ.get(env, "").strip()
    if not data:
        return None
    try:
        base64.b64decode(data, validate=True)
    except (binascii.Error, ValueError):
        raise ValueError(f"{env} is not base64") from None
    return data
