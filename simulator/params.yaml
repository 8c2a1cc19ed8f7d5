# The simulator's parameters (node `simulator`), units in the comments. The robot's body (radius,
# top speeds, accelerations) is the `robot:` section of jde_runtime/config/params.yaml.
# Each key is declared (type, range with unit) in simulator/sim_parameters.py, which the loader
# checks this file against.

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
