#!/usr/bin/env bash
# Create .venv (once) and install jde-nav into it, editable, with the test and benchmark
# extras; re-installs when pyproject.toml changes. Sourced by test.sh and demo.sh.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
PYTHON=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
if [ ! -f .venv/.installed ] || [ pyproject.toml -nt .venv/.installed ]; then
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -e '.[test,bench]'
  touch .venv/.installed
fi
# Compile the numba kernels into their cache now (about 20 s the first time, under 1 s after),
# so no process pays for it while a test or the stack is timing it.
.venv/bin/python -c "from navigation import gradient, lookahead, vicinity; gradient.warm_up(); vicinity.warm_up(); lookahead.warm_up()"
