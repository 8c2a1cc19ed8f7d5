"""Compose hands every password by a file, never the environment: compose.yaml's secrets are
what `jde secrets` writes, and docker/entrypoint.py's copy is readable by the service's user
only once it has dropped root. (The live containers' /proc/PID/environ: docker/verify.sh.)"""

from __future__ import annotations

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


def compose() -> dict:
    return yaml.safe_load((REPO / "compose.yaml").read_text())


def test_every_service_gets_its_role_file_as_a_secret_and_no_password_in_its_environment(
        tmp_path: Path):
    config = compose()
    written = {path.name for path in create(tmp_path / "secrets")}
    files = {name: secret["file"] for name, secret in config["secrets"].items()}
    for name, path in files.items():  # every secret is a file `jde secrets` writes
        assert path.startswith(SECRETS_DIR) and path[len(SECRETS_DIR):] in written, name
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
