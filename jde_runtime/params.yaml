# The runtime's parameters (units in the comments). Every package brings its own nodes' file
# (simulator/params.yaml, schemas/params.yaml); --params FILE (or JDE_PARAMS), one YAML keyed
# by node, overrides any of them value by value, --param key=value one value of one node.

runtime:
  dead_after_s: 0.2            # s: a schema whose liveliness token is gone is dead at once;
                               #    this bounds how long a missing describe reply is waited for
  arbitration_timeout_s: 0.5   # s, wall: a parent that does not answer keeps the old winner

robot:                         # the robot's body, one description for every node (each sees it
                               # as robot.<key>; a scenario file's robot: overrides it)
  radius: 0.25                 # m, a disc
  max_speed: 2.0               # m/s, |V| limit
  max_rotation: 3.0            # rad/s, |W| limit
  accel: 1.5                   # m/s², motor-limited forward acceleration
  brake: 2.5                   # m/s², forward deceleration (also the watchdog stop)
  angular_accel: 6.0           # rad/s²
