"""The Compose stack for real (docker/verify.sh): image, services, a goal from the host.
Needs a Docker engine (or root to start Debian's dockerd) and takes minutes: marked `docker`,
run with ``bash scripts/test.sh -m docker``."""

from __future__ import annotations

import os
import shutil
import subprocess

import pytest

from harness.processes import REPO

pytestmark = pytest.mark.docker


def test_compose_stack_reaches_a_goal():
    if shutil.which("docker") is None and os.geteuid() != 0:
        pytest.skip("no docker client, and not root to install Debian's docker.io")
    result = subprocess.run(["bash", str(REPO / "docker" / "verify.sh")], cwd=REPO,
                            capture_output=True, text=True, timeout=1800)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert "VERIFY OK" in result.stdout
