# Opt-in override: the motor path's real-time priority in containers.
#
#   docker compose -f compose.yaml -f compose.rt.yaml up -d --build
#
# The processes on the motor path take SCHED_FIFO (realtime_priority in their parameters: the
# router, the runtime, the simulator at rate 1 or slower, the driver in control), which an
# unprivileged container user may do only under an RLIMIT_RTPRIO. The engine must let a
# container raise that limit: rootful Docker on a host that allows it does; rootless Docker,
# Podman and most hosted runners refuse it ("error setting rlimit type 14: operation not
# permitted"), and then no container of this file starts. That is why compose.yaml asks for
# nothing of the kind: there each process says once that its priority was refused and runs at
# the normal priority.
x-realtime: &realtime
  ulimits:
    rtprio: 99

services:
  router: *realtime
  runtime: *realtime
  sim: *realtime
  follow-gradient: *realtime
  vff: *realtime
  give-way: *realtime
  recovery: *realtime
