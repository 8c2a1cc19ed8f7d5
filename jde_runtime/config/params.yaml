# The runtime's parameters (units in the comments). Every package brings its own nodes' file
# (simulator/params.yaml, schemas/params.yaml); --params FILE (or JDE_PARAMS), one YAML keyed
# by node, overrides any of them value by value, --param key=value one value of one node.
# Each key is declared (type, range with unit) in jde_runtime/config/runtime_settings.py (the
# runtime, and what every node may have: period, nice, realtime_priority) and
# jde_runtime/config/robot_body.py (robot:); the loader checks this file against them.

runtime:
  dead_after_s: 0.2            # s: a schema whose liveliness token is gone is dead at once;
                               #    this bounds how long a missing describe reply is waited for
  arbitration_timeout_s: 0.5   # s, wall: a parent that does not answer keeps the old winner
  stale_periods: 5.0           # periods: an awake schema silent this long (schema time) ...
  stale_min_wall_s: 1.0        # s wall: ... and this long is STALE; a STALE motor owner, or a
                               #    required child STALE, holds the robot still
  stale_check_s: 0.1           # s wall between two checks
  lease_periods: 2.0           # periods: the motor owner's command lease; this long (schema
                               #    time) without a command from it, the robot is stopped,
                               #    whatever its liveliness says (jde_runtime/core/motor_lease.py)
  tree_queries_per_s: 100.0    # tree queries answered a second on each role's lane (and on
                               #    the common key); more are dropped (query_budget.py)
  lockstep_wait_s: 10.0        # s wall, --lockstep: a schema that does not finish an iteration
                               #    this long after being asked is STALE; the world goes on
  realtime_priority: 10        # SCHED_FIFO priority of every thread (0 = normal policy): the
                               #    router and the motor gate it hosts are on every message's
                               #    path (needs CAP_SYS_NICE; refused, it runs at normal)

robot:                         # the robot's body, one description for every node (each sees it
                               # as robot.<key>; a scenario file's robot: overrides it)
  radius: 0.25                 # m, a disc
  max_speed: 2.0               # m/s, |V| limit
  max_rotation: 3.0            # rad/s, |W| limit
  accel: 1.5                   # m/s², motor-limited forward acceleration
  brake: 2.5                   # m/s², forward deceleration (also the watchdog stop)
  angular_accel: 6.0           # rad/s²
  clearance: 0.05              # m, least room to walls and obstacles kept in clutter: the floor
                               #    of the planner's inflation and of the drivers' margins (VFF's
                               #    guard and arc, Give-Way's walls); below it a run is a near
                               #    miss in jde-eval's summary
  clearance_open: 0.10         # m, the planner's inflation where space allows (it falls back to
                               #    clearance when that closes every way)
  footprint: []                # the body's corners, [[x, y], ...] m in the robot frame (x ahead,
                               #    y left; a convex polygon round the centre of rotation and
                               #    the laser), e.g. BARN's Jackal [[0.23, 0.21], [-0.23, 0.21],
                               #    [-0.23, -0.21], [0.23, -0.21]]; [] = the disc of radius
