"""Secure mode of ``jde up`` and ``jde-eval``: every child under its own role, the hosted router
with the users file (and so the ACL), TLS files handed to whoever needs them, and the refusal
to expose an unauthenticated router beyond loopback."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from jde_runtime.security import acl
from jde_runtime.security.credentials import (
    CREDENTIALS_ENV,
    USERS_FILE,
    check_directory,
    check_private,
    role_environment,
)
from jde_runtime.security.exposure import is_loopback
from jde_runtime.security.vouching import Vouchers
from jde_runtime.security.zenoh_security import TlsFiles
from jde_runtime.transport.zenoh_session import ZenohSettings
from supervisor.supervision import ProcessSpec

RUNTIME_MODULE, SIM_MODULE, SCHEMA_MODULE = ("jde_runtime.transport.runtime_service",
                                             "simulator.sim_service",
                                             "jde_runtime.transport.schema_cli")
ROS2_ROBOT_MODULE = "ros2_bridge.robot"  # plays the simulator's part: the simulator's role
# The live page and the ROS 2 side (rviz2's goals) send goals; other tools only read, and so
# does the ROS 2 side told to take no goal: the observer's credentials are all it gets.
TOOL_ROLES = {"viewer.web": acl.OPERATOR_ROLE, "ros2_bridge.expose": acl.OPERATOR_ROLE}
READ_ONLY_ARG = "--no-goals"


def check_exposure(endpoint: str, secrets_dir: str | None, insecure: bool) -> None:
    """ValueError for a router reachable from other machines without credentials."""
    if secrets_dir is None and not insecure and not is_loopback(endpoint):
        raise ValueError(f"--router {endpoint} is reachable from other machines: anyone there "
                         "could drive the robot. Use --secrets DIR (see `jde secrets`), or "
                         "--insecure if the network is yours alone")


def role_of(spec: ProcessSpec) -> str:
    """The role a child runs under: runtime, sim, its schema name, or for a tool (the live
    view, the recorder) the least one that does its job."""
    if spec.module == SCHEMA_MODULE:
        return spec.name
    if READ_ONLY_ARG in spec.args:
        return acl.OBSERVER
    return {RUNTIME_MODULE: acl.RUNTIME, SIM_MODULE: acl.SIM, ROS2_ROBOT_MODULE: acl.SIM}.get(
        spec.module, TOOL_ROLES.get(spec.module, acl.OBSERVER))


def secure_specs(specs: list[ProcessSpec], secrets_dir: str) -> list[ProcessSpec]:
    """``specs`` with each child's own credentials (the runtime also gets the users file)."""
    directory = check_directory(secrets_dir)
    result = []
    for spec in specs:
        role = role_of(spec)
        role_environment(directory, role)  # (checked now: a bad file fails jde up, not a child)
        # The path of the role's 0600 file, not the password (jde_runtime/security/credentials.py);
        # and no password of the shell that started us (a `set -a; . operator.env`).
        env = {CREDENTIALS_ENV: str((directory / f"{role}.env").resolve()),
               "JDE_ZENOH_USER": "", "JDE_ZENOH_PASSWORD": ""}
        if spec.module == RUNTIME_MODULE:
            env["JDE_ZENOH_USERS"] = str(check_private(directory / USERS_FILE, "users file")
                                         .resolve())
        result.append(dataclasses.replace(spec, env=spec.env + tuple(env.items())))
    return result


def vouchers(specs: list[ProcessSpec]) -> Vouchers:
    """The supervisor's one-time tokens for the schemas of ``specs``, which the runtime checks
    (jde_runtime/security/vouching.py)."""
    runtime = next((spec.name for spec in specs if spec.module == RUNTIME_MODULE), "")
    return Vouchers([spec.name for spec in specs if spec.module == SCHEMA_MODULE], runtime)


def tls_specs(specs: list[ProcessSpec], tls: TlsFiles) -> list[ProcessSpec]:
    """Hand the TLS files to the children: the CA to all, the certificate and key to the
    router host; with JDE_TLS_MTLS, clients present ``client.pem`` / ``client.key`` from the
    CA's directory (the layout of scripts/make-certs.sh)."""
    if not (tls.ca or tls.cert or tls.key):
        return specs
    client = Path(tls.ca).parent if tls.ca else None
    result = []
    for spec in specs:
        env = {"JDE_TLS_CA": _absolute(tls.ca)}
        if spec.module == RUNTIME_MODULE:
            env.update(JDE_TLS_CERT=_absolute(tls.cert), JDE_TLS_KEY=_absolute(tls.key))
        elif tls.mtls and client is not None:
            env.update(JDE_TLS_CERT=str((client / "client.pem").resolve()),
                       JDE_TLS_KEY=str((client / "client.key").resolve()))
        else:
            env.update(JDE_TLS_CERT="", JDE_TLS_KEY="")
        result.append(dataclasses.replace(spec, env=spec.env + tuple(env.items())))
    return result


def client_tls(tls: TlsFiles) -> TlsFiles:
    """The TLS files of a client of the router that ``tls`` describes (jde up's own session)."""
    if tls.mtls and tls.ca:
        client = Path(tls.ca).parent
        return TlsFiles(ca=tls.ca, cert=str(client / "client.pem"),
                        key=str(client / "client.key"), mtls=True)
    return TlsFiles(ca=tls.ca)


def as_role(settings: ZenohSettings, secrets_dir: str | None, role: str) -> ZenohSettings:
    """``settings`` with ``role``'s credentials from the secrets directory (unchanged without)."""
    if secrets_dir is None:
        return settings
    env = role_environment(check_directory(secrets_dir), role)
    return dataclasses.replace(settings, user=env["JDE_ZENOH_USER"],
                               password=env["JDE_ZENOH_PASSWORD"])


def _absolute(path: str | None) -> str:
    return os.path.abspath(path) if path else ""
