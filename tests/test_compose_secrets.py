"""Compose hands every password by a file, never the environment: compose.yaml's secrets are
what `jde secrets` writes, and docker/entrypoint.py's copy is readable by the service's user
only once it has dropped root. (The live containers' /proc/PID/environ: docker/verify.sh.)"""

from __future__ import annotations

import base64
import os
import pwd
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
import yaml

from docker import entrypoint
from jde_runtime.security.credentials import CREDENTIALS_ENV, create, read_env_file
from tests.conftest import REPO

SECRETS_DIR = "${JDE_SECRETS:-./secrets}/"
TLS_KEY = "${JDE_TLS_DIR:-./docker/no-tls}/router.key"  # the router's key: make-certs.sh's
MAKE_CERTS = REPO / "scripts" / "make-certs.sh"


def compose() -> dict:
    return yaml.safe_load((REPO / "compose.yaml").read_text())


def test_every_service_gets_its_role_file_as_a_secret_and_no_password_in_its_environment(
        tmp_path: Path):
    config = compose()
    written = {path.name for path in create(tmp_path / "secrets")}
    files = {name: secret["file"] for name, secret in config["secrets"].items()}
    for name, path in files.items():  # every secret is a file `jde secrets` writes
        assert path == TLS_KEY or (path.startswith(SECRETS_DIR)
                                   and path[len(SECRETS_DIR):] in written), name
    for name, service in config["services"].items():
        # No env file from the secrets directory, no password-bearing variable.
        assert not [f for f in service.get("env_file", []) if f.startswith(SECRETS_DIR)], name
        assert not [key for key in service["environment"]
                    if "PASSWORD" in key or "USERS_DATA" in key], name
        targets = {secret["target"]: files[secret["source"]] for secret in service["secrets"]}
        role = "observer" if name == "router" else name  # the router's health check observes
        assert targets["credentials.env"] == f"{SECRETS_DIR}{role}.env", name
        assert (service["environment"][CREDENTIALS_ENV]
                == str(entrypoint.PRIVATE / "credentials.env")), name
        assert str(entrypoint.PRIVATE) in service["tmpfs"], name  # the copies stay in memory
        # The health check reads the same copy, as jde: it goes through the entrypoint too.
        assert service["healthcheck"]["test"][1:3] == ["python", "/opt/jde/docker/entrypoint.py"]
    router = config["services"]["router"]
    assert {secret["target"]: files[secret["source"]] for secret in router["secrets"]}[
        "users.txt"] == f"{SECRETS_DIR}users.txt"
    assert router["environment"]["JDE_ZENOH_USERS"] == str(entrypoint.PRIVATE / "users.txt")
    # The router's TLS key is a secret as well, named by path (tests/test_security_tls.py runs
    # docker/router.py so).
    assert {secret["target"]: files[secret["source"]] for secret in router["secrets"]}[
        "tls.key"] == TLS_KEY
    assert router["environment"]["JDE_TLS_KEY"] == str(entrypoint.PRIVATE / "tls.key")
    assert (REPO / "docker" / "no-tls" / "router.key").is_file()  # without TLS: a placeholder


def key_material(directory: Path) -> list[str]:
    """What would give a private key of ``directory`` away: each key's PEM body lines and
    the base64 of its whole file (an env file's ``*_DATA`` form)."""
    found = []
    for key in directory.glob("*.key"):
        text = key.read_text()
        found += [line for line in text.splitlines() if line and not line.startswith("-----")]
        found.append(base64.b64encode(key.read_bytes()).decode())
    return found


def test_make_certs_writes_no_private_key_into_an_env_file(tmp_path: Path):
    certs = tmp_path / "certs"
    subprocess.run(["bash", str(MAKE_CERTS), str(certs)], check=True, capture_output=True,
                   timeout=60)
    secrets = key_material(certs)
    assert len(secrets) >= 6  # ca, router and client keys (the control: keys were found)
    for env_file in ("router.env", "client.env"):
        text = (certs / env_file).read_text()
        assert not [s for s in secrets if s in text], env_file
        assert "PRIVATE KEY" not in text and "KEY_DATA" not in text, env_file
    # The control: the env files carry the (public) certificates, base64 as Compose reads them.
    router = read_env_file(certs / "router.env")
    assert base64.b64decode(router["JDE_TLS_CERT_DATA"]) == (certs / "router.pem").read_bytes()


@pytest.mark.skipif(shutil.which("docker-compose") is None, reason="needs docker-compose")
def test_compose_config_with_tls_has_no_private_key_in_any_environment(tmp_path: Path):
    """The configuration Compose itself makes of compose.yaml with TLS (no engine needed):
    the router's key is the file secret tls.key, and no service's environment holds it."""
    certs, secrets = tmp_path / "certs", tmp_path / "secrets"
    subprocess.run(["bash", str(MAKE_CERTS), str(certs)], check=True, capture_output=True,
                   timeout=60)
    create(secrets)
    env = dict(os.environ, JDE_SCHEME="tls", JDE_TLS_DIR=str(certs), JDE_SECRETS=str(secrets))
    result = subprocess.run(["docker-compose", "-f", "compose.yaml", "config"], cwd=REPO,
                            env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    config = yaml.safe_load(result.stdout)
    material = key_material(certs)
    for name, service in config["services"].items():
        values = [str(v) for v in (service.get("environment") or {}).values()]
        assert not [s for s in material if any(s in value for value in values)], name
        assert not [v for v in values if "PRIVATE KEY" in v], name
    router = config["services"]["router"]
    # Controls: the env file was read (the certificate is there), the key goes as a secret.
    assert base64.b64decode(router["environment"]["JDE_TLS_CERT_DATA"]) == (
        certs / "router.pem").read_bytes()
    assert router["environment"]["JDE_TLS_KEY"] == str(entrypoint.PRIVATE / "tls.key")
    source = next(s["source"] for s in router["secrets"] if s["target"] == "tls.key")
    assert Path(config["secrets"][source]["file"]) == certs / "router.key"
    assert router["command"][-1] == "tls/0.0.0.0:7447"


def test_the_image_starts_every_command_through_the_entrypoint():
    dockerfile = (REPO / "Dockerfile").read_text()
    assert 'ENTRYPOINT ["/opt/jde/bin/python", "/opt/jde/docker/entrypoint.py"]' in dockerfile
    # The last stage runs as root only until the entrypoint drops to jde.
    assert "USER " not in dockerfile.rsplit("FROM ", 1)[1]


def test_hand_over_copies_each_secret_to_a_private_file_whole(tmp_path: Path):
    secrets = tmp_path / "run-secrets"
    secrets.mkdir()
    create(tmp_path / "made")
    for name in ("credentials.env", "users.txt"):
        source = tmp_path / "made" / ("vff.env" if name == "credentials.env" else name)
        (secrets / name).write_bytes(source.read_bytes())
    private = tmp_path / "private"
    for _ in range(2):  # again, as each health check does: the copies are replaced
        copies = entrypoint.hand_over(secrets, private, os.getuid(), os.getgid())
    assert sorted(p.name for p in private.iterdir()) == ["credentials.env", "users.txt"]
    assert private.stat().st_mode & 0o777 == 0o700
    for copy in copies:
        assert copy.stat().st_mode & 0o777 == 0o600, copy.name
        assert copy.read_bytes() == (secrets / copy.name).read_bytes()
    assert read_env_file(private / "credentials.env")["JDE_ZENOH_USER"] == "vff"


@pytest.mark.skipif(os.geteuid() != 0, reason="dropping privileges needs root")
def test_the_entrypoint_runs_the_command_unprivileged_reading_only_its_copy():
    # A directory nobody may walk through (pytest's tmp_path is root's alone): the source's
    # own mode, 0600, is then all that bars it.
    base = Path(tempfile.mkdtemp())
    try:
        os.chmod(base, 0o755)
        run_as_nobody(base)
    finally:
        shutil.rmtree(base)


def run_as_nobody(base: Path) -> None:
    user = pwd.getpwnam("nobody")
    secrets, private = base / "secrets", base / "private"
    secrets.mkdir()
    (secrets / "credentials.env").write_text("JDE_ZENOH_USER=vff\nJDE_ZENOH_PASSWORD=s3cret\n")
    os.chmod(secrets / "credentials.env", 0o600)
    script = (f"from docker import entrypoint as e; from pathlib import Path; import sys\n"
              f"e.SECRETS, e.PRIVATE, e.USER = Path({str(secrets)!r}), Path({str(private)!r}), "
              f"'nobody'\nsys.exit(e.main(sys.argv[1:]))\n")
    command = (f"id -u; cat {private}/credentials.env; "
               f"cat {secrets}/credentials.env 2>/dev/null || echo REFUSED")
    result = subprocess.run([sys.executable, "-c", script, "sh", "-c", command], cwd=REPO,
                            env=dict(os.environ, PYTHONPATH=str(REPO)), capture_output=True,
                            text=True, timeout=30)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == str(user.pw_uid)  # the command runs as the user, not root
    assert "JDE_ZENOH_PASSWORD=s3cret" in lines  # its private copy is readable to it
    assert lines[-1] == "REFUSED"  # the mounted secret itself is not
    assert (private / "credentials.env").stat().st_uid == user.pw_uid
