#!/usr/bin/env bash
# Set up a virtual environment (once) and run the default test suite.
# Extra arguments go to pytest, e.g. `bash scripts/test.sh -m slow` or `-k runtime`.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
if ! .venv/bin/python -c "import jde_runtime, zenoh, pymunk, numba, skfmm" 2>/dev/null \
   || [ pyproject.toml -nt .venv/.installed ]; then
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -e '.[test,bench]'
  touch .venv/.installed
fi
.venv/bin/python -m ruff check .
if [ $# -eq 0 ]; then
  set -- -m "not slow and not docker"
fi
exec .venv/bin/python -m pytest "$@"
