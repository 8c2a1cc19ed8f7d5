"""Install jde-nav's dependencies (not jde-nav itself) into the running interpreter's venv.

The image build runs this in a layer of its own, before the sources are copied in, so an
engine that keeps its build cache installs numpy, scipy, numba and Zenoh again only when
`pyproject.toml` or the dependency wheels change, not at every commit.

usage: python install_deps.py PYPROJECT [WHEEL_DIR]   (a WHEEL_DIR with wheels: --no-index)
"""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path


def main() -> int:
    pyproject, *wheels = sys.argv[1:]
    dependencies = tomllib.loads(Path(pyproject).read_text())["project"]["dependencies"]
    offline = bool(wheels) and any(Path(wheels[0]).glob("*.whl"))
    source = ["--no-index", "--find-links", wheels[0]] if offline else []
    command = [sys.executable, "-m", "pip", "install", "--no-cache-dir", *source, *dependencies]
    return subprocess.call(command)


if __name__ == "__main__":
    sys.exit(main())
