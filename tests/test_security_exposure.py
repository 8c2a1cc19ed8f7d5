"""The exposure check in every program that can listen or connect beyond loopback: started as
a user would, without credentials, each refuses at once with one line and exit status 2 and
opens nothing; with credentials (a users file for a router, a role's password for a client)
or --insecure the same command line goes ahead."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

from harness.processes import free_port
from jde_runtime.security.credentials import USERS_FILE, create, role_environment
from jde_runtime.transport.zenoh_session import ZenohSettings, open_session
from tests.conftest import REPO, wait_until

ELSEWHERE = "tcp/192.0.2.7:7447"  # TEST-NET-1: another machine's router, never reached
CLEAN = {k: v for k, v in os.environ.items() if not k.startswith(("JDE_ZENOH", "JDE_INSECURE"))}


def start(*args: str, env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", *args], cwd=REPO, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env={**CLEAN, "PYTHONPATH": str(REPO), **(env or {})})


def listening(port: int) -> bool:
    with socket.socket() as probe:
        probe.settimeout(0.2)
        return probe.connect_ex(("127.0.0.1", port)) == 0


def refused(process: subprocess.Popen[str], what: str) -> str:
    try:
        _, err = process.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        process.kill()
        process.communicate()
        raise AssertionError(f"{what} went ahead without credentials") from None
    lines = err.strip().splitlines()
    assert process.returncode == 2 and len(lines) == 1, (what, process.returncode, err[-2000:])
    assert "--insecure" in lines[0], lines[0]
    return lines[0]


def still_running(process: subprocess.Popen[str], what: str, seconds: float = 3.0) -> None:
    try:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            assert process.poll() is None, (what, process.communicate()[1][-2000:])
            time.sleep(0.1)
    finally:
        process.kill()
        process.communicate()


def test_every_program_refuses_beyond_loopback_without_credentials(tmp_path: Path):
    port = free_port()
    exposed = f"tcp/0.0.0.0:{port}"
    recording = tmp_path / "run.mcap"
    recording.write_bytes(b"")  # replay refuses the exposure before it reads the file
    attempts = {
        "jde-runtime": start("jde_runtime.transport.runtime_service", "--router", exposed),
        "jde-router": start("docker.router", "--router", exposed),
        "jde replay": start("viewer.replay", str(recording), "--router", exposed),
        "jde-sim": start("simulator.sim_service", "--router", ELSEWHERE),
        "jde-schema": start("jde_runtime.transport.schema_cli", "vff", "--router", ELSEWHERE),
        "jde-ctl": start("operator_tools.ctl", "status", "--router", ELSEWHERE),
        "jde record": start("viewer.record", "--out", str(tmp_path / "r.mcap"),
                            "--router", ELSEWHERE),
        "jde view --host": start("viewer.web", "--host", "0.0.0.0", "--port", "0"),
    }
    for what, process in attempts.items():
        refused(process, what)
    assert not listening(port), "a refused router listens all the same"
    # Positive controls, same command lines: the runtime with a users file hosts its router
    # there (a role's session gets in); a client with a role's password, or --insecure, goes
    # ahead (waiting for the router elsewhere).
    secrets = tmp_path / "secrets"
    create(secrets)
    runtime = start("jde_runtime.transport.runtime_service", "--router", exposed,
                    env={**role_environment(secrets, "runtime"),
                         "JDE_ZENOH_USERS": str(secrets / USERS_FILE)})
    try:
        observer = role_environment(secrets, "observer")
        session = open_session(ZenohSettings(router=f"tcp/127.0.0.1:{port}",
                                             user=observer["JDE_ZENOH_USER"],
                                             password=observer["JDE_ZENOH_PASSWORD"]),
                               wait_s=60)
        session.close()
        wait_until(lambda: listening(port), 10, what="the secure runtime's router")
    finally:
        runtime.kill()
        runtime.communicate()
    still_running(start("jde_runtime.transport.schema_cli", "vff", "--router", ELSEWHERE,
                        env=role_environment(secrets, "vff")), "jde-schema with vff's password")
    _, err = start("operator_tools.ctl", "status", "--router", ELSEWHERE,
                   "--insecure").communicate(timeout=60)
    assert "no router at" in err and "--insecure" not in err, err  # it tried to connect
