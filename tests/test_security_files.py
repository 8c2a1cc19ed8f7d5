"""Credential files: `jde secrets` makes them private, and every reader refuses one that group
or others can read, with a one-line error (real programs, exit status 2)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from bringup.secure import check_exposure, is_loopback
from jde_runtime.config.declarations import declaration, refusals, wire_ranges
from jde_runtime.security import acl
from jde_runtime.security.credentials import InsecureFile, read_env_file, role_environment
from tests.conftest import REPO, free_port


def run(*args: str, env: dict[str, str] | None = None,
        timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", *args], cwd=REPO, capture_output=True,
                          text=True, timeout=timeout,
                          env={**os.environ, "PYTHONPATH": str(REPO), **(env or {})})


def one_line(result: subprocess.CompletedProcess[str]) -> str:
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    return lines[0]


@pytest.fixture
def secrets(tmp_path: Path) -> Path:
    directory = tmp_path / "secrets"
    result = run("bringup.jde", "secrets", str(directory))
    assert result.returncode == 0, result.stderr
    return directory


def test_jde_secrets_writes_private_files_per_role(secrets: Path):
    assert secrets.stat().st_mode & 0o777 == 0o700
    names = {p.name for p in secrets.iterdir()}
    assert {f"{role}.env" for role in acl.roles()} | {"users.txt", "router.json5"} == names
    for path in secrets.iterdir():
        assert path.stat().st_mode & 0o777 == 0o600, path.name
    passwords = {role: role_environment(secrets, role)["JDE_ZENOH_PASSWORD"]
                 for role in acl.roles()}
    assert len(set(passwords.values())) == len(acl.roles())  # one credential per role
    assert read_env_file(secrets / "operator.env")["JDE_ZENOH_USER"] == "operator"
    users = (secrets / "users.txt").read_text().splitlines()
    assert sorted(line.split(":")[0] for line in users) == sorted(acl.roles())

    again = run("bringup.jde", "secrets", str(secrets))
    assert again.returncode == 2 and "use --force" in one_line(again)
    forced = run("bringup.jde", "secrets", str(secrets), "--force")
    assert forced.returncode == 0
    assert role_environment(secrets, "operator")["JDE_ZENOH_PASSWORD"] != passwords["operator"]


def test_a_0644_credentials_file_is_refused(secrets: Path):
    (secrets / "operator.env").chmod(0o644)
    with pytest.raises(InsecureFile, match="chmod 600"):
        role_environment(secrets, "operator")
    result = run("bringup.jde", "up", "--secrets", str(secrets), "--router",
                 f"tcp/127.0.0.1:{free_port()}")
    assert result.returncode == 2
    assert "operator.env: mode 0644 lets group or others read it" in one_line(result)
    (secrets / "operator.env").chmod(0o600)

    (secrets / "users.txt").chmod(0o644)  # the router's users file
    result = run("jde_runtime.transport.runtime_service",
                 env={"JDE_ZENOH_USERS": str(secrets / "users.txt"),
                                             "JDE_ROUTER": f"tcp/127.0.0.1:{free_port()}"})
    assert result.returncode == 2 and "refusing users file" in one_line(result)
    (secrets / "users.txt").chmod(0o600)

    secrets.chmod(0o755)  # a directory others can list
    result = run("bringup.jde", "up", "--secrets", str(secrets))
    assert result.returncode == 2 and "refusing secrets directory" in one_line(result)


def test_a_readable_tls_key_is_refused(tmp_path: Path):
    key = tmp_path / "router.key"
    key.write_text("not really a key\n")
    key.chmod(0o644)
    result = run("jde_runtime.transport.runtime_service", "--router",
                 f"tls/127.0.0.1:{free_port()}",
                 "--tls-cert", str(key), "--tls-key", str(key))
    assert result.returncode == 2 and "refusing TLS private key" in one_line(result)


def test_jde_up_refuses_an_exposed_router_without_credentials():
    result = run("bringup.jde", "up", "--router", "tcp/0.0.0.0:7447")
    assert result.returncode == 2 and "--secrets DIR" in one_line(result)
    assert is_loopback("tcp/127.0.0.1:7447") and is_loopback("tcp/[::1]:7447")
    assert is_loopback("tcp/localhost:7447") and not is_loopback("tcp/robot.lan:7447")
    check_exposure("tcp/10.0.0.2:7447", None, insecure=True)  # the user's explicit choice
    check_exposure("tcp/10.0.0.2:7447", "DIR", insecure=False)
    with pytest.raises(ValueError):
        check_exposure("tcp/10.0.0.2:7447", None, insecure=False)


def test_jde_lists_its_subcommands():
    result = run("bringup.jde", "--help")
    assert result.returncode == 0 and "secrets" in result.stdout and "up" in result.stdout


def test_modulation_is_declared_per_schema():
    vff = wire_ranges("vff")
    assert refusals(vff, {"goal_id": 3}) == {}
    assert "security_front_reach" in refusals(vff, {"security_front_reach": 0.0})
    navigation = wire_ranges("navigation")
    assert "goal_x" in refusals(navigation, {"goal_x": float("inf")})
    assert "goal_id" in refusals(navigation, {"goal_id": True})
    assert refusals(None, {"anything": 1}) == {}  # an undeclared (custom) schema
    assert declaration("navigation").operator_root and not declaration("vff").operator_root


def test_acl_denies_by_default_and_grants_per_role():
    config = acl.access_control(list(acl.roles()))
    assert config["enabled"] and config["default_permission"] == "deny"
    puts = {rule["id"]: rule["key_exprs"] for rule in config["rules"]
            if rule["id"].endswith("/put")}
    assert [role for role, keys in puts.items() if "jde/*/motors" in keys] == ["runtime/put"]
    assert "observer/put" not in puts
    assert "jde/*/stimulus/gradient" in puts["build-gradient/put"]
    assert "jde/*/stimulus/gradient" not in puts["vff/put"]
