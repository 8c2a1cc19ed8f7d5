#!/usr/bin/env bash
# The main job in one command: set up .venv (once), bring up the whole stack (router, runtime,
# simulator, the four navigation schemas, each its own process), send the robot across the
# office map, show its progress, write the paper's Fig. 5 of the run to run.png, and stop
# everything. Arguments go to `jde up`, e.g. `bash scripts/demo.sh --rate 1` (real time).
set -euo pipefail
source "$(dirname "$0")/setup.sh"
exec .venv/bin/jde up --scenario scenarios/paper.yaml --scenario-name office-remote \
  --rate 5 --goal 37 3 --figure run.png --once --health-period 5 "$@"
