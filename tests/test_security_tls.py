"""TLS: the whole secure stack over a tls/ endpoint with the certificates scripts/make-certs.sh
makes, and what a client without the right certificate gets."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import zenoh

from jde_runtime.security.credentials import create, read_env_file
from jde_runtime.security.zenoh_security import TlsFiles
from jde_runtime.transport.zenoh_session import ZenohSettings, make_config
from tests.conftest import REPO, free_port, wait_until
from tests.secure_stack import SecureStack, tree

MAKE_CERTS = REPO / "scripts" / "make-certs.sh"


def make_certs(directory: Path) -> Path:
    subprocess.run(["bash", str(MAKE_CERTS), str(directory)], check=True, capture_output=True,
                   timeout=60)
    return directory


@pytest.fixture(scope="module")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_certs(tmp_path_factory.mktemp("certs") / "tls")


def tls_env(certs: Path, *, router: bool) -> dict[str, str]:
    env = {"JDE_TLS_CA": str(certs / "ca.pem")}
    if router:
        env.update(JDE_TLS_CERT=str(certs / "router.pem"), JDE_TLS_KEY=str(certs / "router.key"))
    return env


def test_make_certs_keeps_keys_private(certs: Path):
    for name in ("ca.key", "router.key", "client.key", "router.env", "client.env"):
        assert (certs / name).stat().st_mode & 0o077 == 0, name
    assert (certs.stat().st_mode & 0o777) == 0o700


@pytest.mark.parametrize("mutual", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_whole_stack_runs_over_tls(certs: Path, tmp_path: Path, mutual: bool):
    secrets = tmp_path / "secrets"
    create(secrets)
    endpoint = f"tls/127.0.0.1:{free_port()}"
    command = [sys.executable, "-m", "bringup.jde", "up", "--secrets", str(secrets),
               "--router", endpoint, "--tls-ca", str(certs / "ca.pem"),
               "--tls-cert", str(certs / "router.pem"), "--tls-key", str(certs / "router.key"),
               "--map", "small", "--rate", "5", "--goal", "3", "2", "--once",
               "--health-period", "0"]
    env = dict(os.environ, PYTHONPATH=str(REPO), JDE_TLS_MTLS="1" if mutual else "")
    result = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True,
                            timeout=240)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-2000:]
    assert "arrived" in result.stdout and f"router {endpoint}" in result.stdout


def test_tls_router_refuses_clients_without_its_ca(certs: Path, tmp_path: Path):
    stack = SecureStack(tmp_path, scheme="tls")
    other = make_certs(tmp_path / "other-ca")
    try:
        stack.start_runtime(env=tls_env(certs, router=True))
        good = stack.settings("operator")
        trusted = ZenohSettings(router=good.router, user=good.user, password=good.password,
                                tls=TlsFiles(ca=str(certs / "ca.pem")))
        session = None
        for _ in range(40):  # the router is starting
            session = stack.try_open(trusted)
            if session is not None:
                break
        assert session is not None  # control: the right CA and password
        wait_until(lambda: tree(session, stack.lane("operator")), 20,
                   what="the runtime's tree over TLS")
        plain = ZenohSettings(router=good.router.replace("tls/", "tcp/"), user=good.user,
                              password=good.password)
        assert stack.try_open(plain) is None  # no TLS on a TLS port
        forged = ZenohSettings(router=good.router, user=good.user, password=good.password,
                               tls=TlsFiles(ca=str(other / "ca.pem")))
        assert stack.try_open(forged) is None  # the router's certificate is not from that CA
        with pytest.raises(ValueError, match="needs the CA"):
            make_config(ZenohSettings(router=good.router, user=good.user,
                                      password=good.password))
    finally:
        stack.close()


def test_mutual_tls_requires_a_client_certificate(certs: Path, tmp_path: Path):
    stack = SecureStack(tmp_path, scheme="tls")
    try:
        stack.start_runtime(env={**tls_env(certs, router=True), "JDE_TLS_MTLS": "1"})
        base = stack.settings("observer")
        with_cert = ZenohSettings(router=base.router, user=base.user, password=base.password,
                                  tls=TlsFiles(ca=str(certs / "ca.pem"),
                                               cert=str(certs / "client.pem"),
                                               key=str(certs / "client.key")))
        session = None
        for _ in range(40):
            session = stack.try_open(with_cert)
            if session is not None:
                break
        assert session is not None  # control
        without = ZenohSettings(router=base.router, user=base.user, password=base.password,
                                tls=TlsFiles(ca=str(certs / "ca.pem")))
        assert stack.try_open(without) is None
    finally:
        stack.close()


def test_compose_router_takes_users_and_key_by_file_and_certificates_as_env_data(
        certs: Path, tmp_path: Path):
    """docker/router.py as the Compose file runs it: the users file and the TLS key by path
    (Compose secrets), the certificates as env data (make-certs.sh's router.env)."""
    stack = SecureStack(tmp_path, scheme="tls")
    try:
        env = {"JDE_ZENOH_USERS": str(stack.secrets / "users.txt"),
               "JDE_TLS_KEY": str(certs / "router.key"), **read_env_file(certs / "router.env")}
        stack.processes.start("router", "docker.router", "--router", stack.endpoint, env=env)
        ca_data = read_env_file(certs / "client.env")["JDE_TLS_CA_DATA"]
        base = stack.settings("operator")
        operator = ZenohSettings(router=base.router, user=base.user, password=base.password,
                                 tls=TlsFiles(ca_data=ca_data))
        session = None
        for _ in range(40):
            session = stack.try_open(operator)
            if session is not None:
                break
        assert session is not None
        anonymous = ZenohSettings(router=base.router, tls=TlsFiles(ca_data=ca_data))
        assert stack.try_open(anonymous) is None
        # The ACL is on: the operator's put on the motors never reaches the simulator, the
        # runtime's does (sent after it on the same router: once the runtime's is heard, the
        # operator's would have been too; the listener is known to be subscribed).
        heard: list[bytes] = []

        def open_as(role: str) -> zenoh.Session:
            settings = stack.settings(role)
            opened = stack.try_open(ZenohSettings(router=settings.router, user=settings.user,
                                                  password=settings.password,
                                                  tls=TlsFiles(ca_data=ca_data)))
            assert opened is not None, role
            return opened

        listener, runtime = open_as("sim"), open_as("runtime")
        listener.declare_subscriber(stack.keys.motors,
                                    lambda sample: heard.append(sample.payload.to_bytes()))
        deadline = time.monotonic() + 10.0
        while b"runtime" not in heard and time.monotonic() < deadline:
            session.put(stack.keys.motors, b"operator")
            runtime.put(stack.keys.motors, b"runtime")
            time.sleep(0.1)
        assert b"runtime" in heard  # the positive control: the legitimate path works
        assert b"operator" not in heard
    finally:
        stack.close()
