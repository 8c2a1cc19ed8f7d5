#!/usr/bin/env bash
# Create .venv (once) and install jde-nav into it, editable, with the extras in JDE_EXTRAS
# (default: test,bench; CI adds ros2, the ROS 2 wheels of `jde ros2`); re-installs when
# pyproject.toml or the extras change. Sourced by test.sh and demo.sh.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
PYTHON=${PYTHON:-python3}
EXTRAS=${JDE_EXTRAS:-test,bench}
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
if [ ! -f .venv/.installed ] || [ pyproject.toml -nt .venv/.installed ] \
    || [ "$(cat .venv/.installed)" != "$EXTRAS" ]; then
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -e ".[$EXTRAS]"
  echo "$EXTRAS" > .venv/.installed
fi
# Compile the numba kernels into their cache now (about 20 s the first time, under 1 s after),
# so no process pays for it while a test or the stack is timing it.
.venv/bin/python -c "from navigation import gradient, lookahead, vicinity; gradient.warm_up(); vicinity.warm_up(); lookahead.warm_up()"
