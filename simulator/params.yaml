# The simulator's parameters (node `simulator`), units in the comments. The robot's body (radius,
# top speeds, accelerations) is the `robot:` section of jde_runtime/config/params.yaml.

simulator:
  dt: 0.01                     # s, physics step (sim time); the periods below are multiples
  clock_hz: 50.0               # Hz sim time, Clock publication
  pose_hz: 20.0                # Hz sim time, Pose (robot and intruder)
  laser_hz: 10.0               # Hz sim time, LaserScan
  laser_beams: 180             # beams per scan
  laser_fov_deg: 180.0         # deg, field of view centred ahead
  laser_range: 8.0             # m, maximum range (= no echo)
  laser_noise: 0.0             # m, std of the Gaussian range noise (0 = none)
  watchdog_s: 0.3              # s sim time without a valid motor command → brake to a stop
  max_command_age_s: 0.5       # s WALL since the sim was at a command's stamp: older ones (a
                               #    queue drained after a partition) never drive
  intruder_radius: 0.25        # m, the teleoperated second robot (the robot's speeds and
                               #    accelerations)
  mass: 20.0                   # kg (inertia: a uniform disc)
  friction: 0.35               # tyre friction coefficient: lateral grip ≤ friction × g
  seed: null                   # laser noise seed (null = random)
  stats_period_s: 1.0          # s wall time between SimStats
  latency_window: 2000         # samples in the command latency percentiles
  lockstep_wait_s: 30.0        # s wall, --lockstep: held this long without the runtime's grant,
                               #    the world goes on alone (a hung runtime), until it grants again
  realtime_priority: 10        # SCHED_FIFO priority of every thread (0 = normal policy), taken
                               #    only at --rate 1 or slower: it is then the robot, paced by the
                               #    wall clock; faster it would take a core from the schemas

# Allowed values (format: jde_runtime/config/params.yaml): a --param outside them is refused.
ranges:
  simulator:
    dt: 0.0001..0.05 s
    clock_hz: 0.1..10000 Hz
    pose_hz: 0.1..10000 Hz
    laser_hz: 0.1..10000 Hz
    laser_beams: 1..100000 beams
    laser_fov_deg: 1..360 deg
    laser_range: 0.1..1000 m
    laser_noise: 0..10 m
    watchdog_s: 0.001..3600 s
    max_command_age_s: 0.01..3600 s
    intruder_radius: 0.01..10 m
    mass: 0.01..1000000 kg
    friction: 0.001..10
    seed: 0..4294967295
    stats_period_s: 0.01..3600 s
    latency_window: 1..1000000 samples
    lockstep_wait_s: 0.05..3600 s
