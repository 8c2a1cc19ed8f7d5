#!/usr/bin/env bash
# Set up .venv (once) and run ruff and the default test suite (everything but `slow` and
# `docker`). Extra arguments go to pytest instead, e.g. `bash scripts/test.sh -m slow`.
set -euo pipefail
source "$(dirname "$0")/setup.sh"
.venv/bin/python -m ruff check .
if [ $# -eq 0 ]; then
  set -- -m "not slow and not docker"
fi
exec .venv/bin/python -m pytest "$@"
