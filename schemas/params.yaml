# The navigation schemas' parameters, keyed by node, units in the comments. What depends on the
# robot's size and speeds derives from the robot: section (jde_runtime/config/params.yaml; see
# schemas/body.py): these sections hold only margins beyond the body.
# Each key is declared (type, range with unit, modulated or not) in schemas/navigation_parameters.py,
# which the loader checks this file against.

navigation:
  nice: 5                      # niceness added at start (0..19): the schemas due at the same
                               #    instant as the drivers yield the CPU to them (the motor
                               #    path: VFF, Follow-Gradient, Give-Way and the tracker it
                               #    reads at 0; the supervisor and Recovery at 5; planning at 10)
                               #    A driver also takes a real-time priority while ACTIVE
                               #    (realtime_priority): the one in control preempts the rest
  period: 0.2                  # s, sim time between iterations (paper: 200 ms)
  goal_x: 0.0                  # m, world frame: the destination (modulation parameter)
  goal_y: 0.0                  # m
  goal_id: 0                   # >= 1: a new value is a new goal, even at the same place; 0 = none
  proximity_threshold: 0.4     # m: the goal is reached (preconditions stop holding) this close
  stuck_timeout_s: 40.0        # s sim time: failure "stuck" when distance_left has not fallen
  stuck_progress: 0.5          #    by stuck_progress m within stuck_timeout_s (Recovery tries
                               #    its turns before)
  replan_after_s: 3.0          # s sim time without that progress before the planner is woken
                               #    again to put the sensed obstacles into the field (0: as
                               #    soon as the robot drives: BARN without a map 0.33-0.36 →
                               #    0.40-0.42 score, but success 1.0 → 0.90-0.97 with contacts,
                               #    VFF wedged in the gaps the sensed field routes through)
  goal_timeout_s: 300.0        # s sim time from the goal to failure "timeout"
  plan_timeout_s: 30.0         # s WALL time allowed to capture the map and build the field
                               #    (computing costs wall time at any sim rate)
  map_timeout_s: 2.0           # s wall: wait for one reply of the map query
  planner: build-gradient      # perceptive child that builds the distance field
  drivers: follow-gradient,vff,give-way,recovery  # actuation children woken once the field
                               #    is built
  perception: obstacles        # perceptive children woken with them (unexpected obstacles)
  priority: give-way,recovery,vff,follow-gradient  # arbitration: the first READY wins
  default_driver: follow-gradient  # arbitration winner when no child is READY
  trace_dir: traces            # directory of the run traces (npz + png), relative to the cwd
  settle_s: 3.0                # s sim time: after the outcome keep recording the pose until the
                               #    robot stops (speed < settle_speed), at most this long
  settle_speed: 0.02           # m/s

build-gradient:
  nice: 10                     # yields the CPU to the motor path
  period: 0.1                  # s, sim time between checks for a new goal (perceptive)
  goal_x: 0.0                  # m, world frame: destination (modulation from Navigation)
  goal_y: 0.0                  # m
  goal_id: 0                   # goal the field is built for (modulation); 0 = none
  map_timeout_s: 2.0           # s wall: wait for one reply of the map query
  inflation_margin: 0.1        # m: cells closer than robot.radius + this to an occupied cell
                               #    are impassable (a margin at door corners)
  obstacle_influence: 0.75     # m: the obstacle field is zero beyond this distance from the
                               #    inflated obstacle boundary (half the inflated 2.5 m corridor:
                               #    its valley's floor is the middle, where the robot comes back
                               #    to after a detour; the look-ahead keeps it from zigzagging)
  obstacle_peak: 0.6           # m (field units): obstacle field at the inflated boundary; keep it
                               #    below obstacle_influence so the field has no local minima
  stop_at_start: false         # true: the wave stops once it has passed the robot (as in the
                               #    paper); false: it fills the whole reachable map
  stop_margin: 2.0             # m: with stop_at_start, how far past the robot the wave goes on
  seed_radius: 3.0             # cells: cells this close to the goal (in line of sight) get the
                               #    exact Euclidean distance before the wave starts
  route_step: 0.5              # cells: step of the gradient descent that draws the route
  replan_margin: 5.0           # m: updates with sensed obstacles rerun the wave until this far
                               #    past the robot's value (farther cells become unreached)

follow-gradient:
  nice: 0                      # on the motor path
  realtime_priority: 10        # SCHED_FIFO priority while ACTIVE (0 = never; needs
                               #    CAP_SYS_NICE, else the normal priority)
  goal_id: 0                   # goal whose field is followed (modulation from Navigation)
  input_timeout_s: 0.5         # s sim time: an older pose is not used (the robot brakes)
  period: 0.1                  # s, sim time between iterations
  vicinity: 5                  # cells: side of the window searched for the lowest field value
                               #    (3 or 5), when lookahead_m is 0 (the paper's follower)
  lookahead_m: 0.3             # m: aim at where steepest descent down the field leads after
  lookahead_s: 0.5             #    lookahead_m + lookahead_s × |V| m (navigation/lookahead.py):
                               #    the vicinity in metres, growing with the speed
  turn_accel: 1.5              # m/s²: V through the turn ahead keeps V²·curvature below this
                               #    (0 = off)
  v_max: 1.8                   # m/s: top translation speed, aligned and far from the goal
  v_near: 0.2                  # m/s: translation speed at the goal (speed control on)
  w_max: 1.5                   # rad/s: largest rotation speed
  w_gain: 2.0                  # rad/s per rad: proportional gain of W on the angle error
  angle_ok: 0.2                # rad: angle error up to which V is not reduced
  angle_stop: 0.8              # rad: angle error from which the robot does not advance
  angle_linear: 0.5            # rad: W is proportional up to this error, saturated from
                               #    angle_saturate on
  angle_saturate: 1.0          # rad
  speed_control: true          # slow down as the field value (distance to goal) falls
  slow_distance: 2.5           # m: field value below which speed control slows the robot
  drive_control: true          # bound the INCREASE of |V| and |W| from one iteration to the
                               #    next (slowing down is never delayed)
  max_dv: 0.12                 # m/s per iteration (1.2 m/s² at 100 ms)
  max_dw: 0.4                  # rad/s per iteration

vff:
  nice: 0                      # on the motor path
  realtime_priority: 10        # SCHED_FIFO priority while ACTIVE (0 = never; needs
                               #    CAP_SYS_NICE, else the normal priority)
  goal_id: 0                   # goal whose field attracts (modulation from Navigation)
  input_timeout_s: 0.5         # s sim time: an older scan or pose is not used (preconditions
                               #    false, the robot brakes)
  period: 0.1                  # s, sim time between iterations
  iterate_on_scan: false       # also iterate on each scan as it arrives (read at start): for
                               #    a ROS 2 laser, whose scans fall at any phase of the period
                               #    (jde up --ros2 robot sets it); the simulator's fall on it
  security_front_reach: 0.95   # m: security rectangle ahead of the robot's front edge (> the
                               #    stop from 1.8 m/s at 2.5 m/s²: 0.65 m, + latency)
  security_back_reach: 0.0     # m: behind its back edge
  security_side_margin: 0.07   # m: beyond its sides
  security_front_min_reach: 0.3  # m ahead of the front edge at standstill: the front grows
                               #    with the stopping distance at the current speed (guard_
                               #    reaction_s, guard_decel) up to security_front_reach
  ignore_mapped: true          # echoes of the map's obstacles (on impassable field cells, which
                               #    Follow-Gradient already avoids) invade only the contact
                               #    rectangle (false: the paper's VFF, every echo counts)
  contact_margin: 0.04         # m beyond the body: the contact rectangle
  arc_guard: true              # READY as well when an echo (of any kind) comes within
                               #    arc_margin of the body's stopping arc at the present speed
                               #    and turn (what Follow-Gradient is about to run into)
  arc_margin: 0.02             # m beyond the body: an echo (of any kind) this close to the
                               #    stopping arc at the present speed and turn makes VFF READY
  way_margin: 0.2              # m beyond the body: an unexpected echo within robot.radius + this
                               #    of the line along the attraction (up to window) blocks the
                               #    way: VFF detours round it; otherwise the walls only centre
                               #    the robot (doors, the narrow passage)
  way_reach: 0.8               # m beyond the security front: an unexpected echo on the way (as
                               #    above) this far ahead makes VFF READY: the detour starts
                               #    before the obstacle is in the rectangle
  mapped_reach: 0.6            # m: how far ahead the map's obstacles close a detour corridor
                               #    (unexpected ones: window)
  detour: true                 # a blocked way is left by the free corridor (robot.radius +
                               #    way_margin wide) nearest the attraction (false: by the
                               #    repulsion's push, the paper's VFF)
  lookahead_m: 0.3             # m: the attraction aims down the field as Follow-Gradient's
  lookahead_s: 0.5             #    does (0: the vicinity)
  window: 1.5                  # m: laser points farther than this do not repel
  vicinity: 5                  # cells: window giving the attraction direction (3 or 5)
  repulsion_gain: 0.015        # per degree of scan: repulsion of one point at 1 m, relative to
                               #    the unit attraction along the field gradient (∝ 1/d²)
  v_max: 0.6                   # m/s: top translation speed under VFF
  v_near: 0.15                 # m/s: translation speed at the goal (speed control on)
  w_max: 1.5                   # rad/s
  w_gain: 2.0                  # rad/s per rad
  angle_ok: 0.2                # rad (as follow-gradient)
  angle_stop: 0.9              # rad
  angle_linear: 0.5            # rad
  angle_saturate: 1.0          # rad
  speed_control: true
  slow_distance: 1.5           # m
  drive_control: true          # as follow-gradient: only increases are bounded
  max_dv: 0.1                  # m/s per iteration
  max_dw: 0.4                  # rad/s per iteration
  clearance_stop: 0.3          # m: nearest laser point ahead at which V falls to v_close
  clearance_slow: 0.8          # m: nearest point ahead from which V is no longer reduced
  v_close: 0.05                # m/s: translation speed with an obstacle at clearance_stop
  memory_s: 0.8                # s sim time: echoes that left the laser's view (sides, back)
                               #    still count for the rectangle and repel this long
  memory_cell: 0.05            # m: grid of that memory (one remembered echo per cell)
  hold_s: 0.3                  # s sim time: VFF stays READY this long after the rectangle was
                               #    last invaded (no flapping at its edge)
  guard_margin: 0.08           # m: the speed guard keeps the robot's edge this far from echoes
  guard_decel: 2.0             # m/s²: braking the guard counts on (at most robot.brake)
  guard_reaction_s: 0.15       # s: an iteration (0.1 s) plus transport before braking starts

obstacles:
  nice: 0                      # on the motor path: Give-Way sees a walker through its tracks
  period: 0.1                  # s sim time between checks for a new scan (perceptive)
  goal_id: 0                   # goal whose field tells the map's echoes apart (modulation)
  persist_s: 1.0               # s and scans a cell must have been hit, and not crossed by a
  persist_hits: 5              #    beam since, to be a sensed (static, unexpected) obstacle
  mover_clearance: 0.3         # m beyond a mover's radius: its cells are not sensed obstacles
  sensed_period_s: 0.3         # s sim time between two looks at what changed in the sensed cells
  fresh_s: 1.5                 # s: an echo whose inside (fresh_depth m behind it along the
  fresh_depth: 0.1             #    beam) a beam crossed this recently walked in
  gap: 0.3                     # m between neighbouring unexpected echoes that splits a cluster
  min_points: 2                # echoes of a cluster
  max_extent: 1.4              # m: a longer cluster is wall-like, not a mover
  min_radius: 0.1              # m: bounds of a cluster's estimated radius
  max_radius: 0.6              # m
  gate: 0.5                    # m (+ speed × dt): how far from a track's prediction a cluster
                               #    may be to continue it
  window_s: 0.8                # s of positions a track's velocity is fitted over
  coast_s: 1.0                 # s a track out of sight is still predicted (out of the 180° view)
  moving_speed: 0.15           # m/s from which a track is a mover
  min_hits: 3                  # scans before a track's velocity counts (4 let a 1.9 m/s mover
                               #    close 0.8 m before it counted)
  moving_distance: 0.25        # m a mover has travelled over window_s (a still thing seen from
                               #    a moving robot wobbles, but goes nowhere)
  moving_evidence: 1           # scans that found a mover on cells seen free just before
  fresh_fraction: 0.5          #    (at least this fraction of its echoes: it walked in)
  still_s: 2.0                 # s a mover stays one after it last moved (turning round)

give-way:
  nice: 0                      # on the motor path: it must see a walker in time at any load
  realtime_priority: 10        # SCHED_FIFO priority while ACTIVE (0 = never; needs
                               #    CAP_SYS_NICE, else the normal priority)
  goal_id: 0                   # goal whose field gives the robot's way (modulation)
  input_timeout_s: 0.5         # s sim time: older scans, poses or tracks are not used
  period: 0.1                  # s sim time between iterations
  hold_s: 1.0                  # s: READY this long after the last threat
  horizon_s: 3.0               # s a sampled command is predicted for (movers: constant velocity)
  standstill_s: 3.0            # s the robot is then predicted standing where it stopped (not in
                               #    a mover's way: it must not wait where it will be walked into)
  step_s: 0.2                  # s between predicted poses
  threat_margin: 0.7           # m between the bodies: a mover coming this close to the robot on
                               #    its way (at its speed, at least min_speed) is a threat
  min_speed: 0.5               # m/s: the robot's own course is predicted at least this fast (a
                               #    robot standing in a mover's path is still in it)
  keep_margin: 0.15            # m between the bodies the chosen motion keeps over the horizon
  static_margin: 0.1           # m from the body to every other echo (walls)
  v_max: 1.2                   # m/s: forward samples up to this (at most robot.max_speed)
  fast_v_max: 2.0              # m/s: up to this with a mover faster than walking_speed (out of
                               #    a 2 m/s mover's way at the robot's pace; at most max_speed)
  v_back: 0.5                  # m/s: backwards at most
  w_max: 2.5                   # rad/s (turning round to retreat is part of giving way)
  clearance_weight: 0.3        # progress (m) one metre more clearance from a mover is worth
                               #    (up to half a metre)
  stick: 0.15                  # progress (m) keeping the previous choice is worth (no dither)
  violation_weight: 100.0      # progress (m) lost per metre the keep margin is not kept
  spread: 0.05                 # m/s: a mover's predicted radius grows this fast (it may turn)
  turn_spread: 0.5             # m/s: and this much faster once it has reached a wall
  max_spread: 0.15             # m: the growth is at most this (a person in the middle of a
                               #    2.5 m corridor can still be passed)
  along_spread: 0.2            # m/s: and grows this fast along its line of travel (it may stop,
                               #    speed up or turn round, and its tracked velocity lags a turn
                               #    by ~0.5 s), which leaves the room beside it as it is
  max_along_spread: 0.3        # m: that growth is at most this
  walking_speed: 1.0           # m/s: a mover faster than this is kept farther from (threat and
  fast_margin_s: 0.0           #    keep margins), by this many s × its speed beyond it (0.3 did
                               #    worse on our seeded DynaBARN-style sets: 0 until it helps)
  latency_s: 0.1               # s from the pose a command is chosen on to its arrival at the
                               #    base (an iteration, the transport): until then the
                               #    prediction keeps the present motion

recovery:
  nice: 5                      # a driver seldom in control: yields to VFF and Follow-Gradient
  realtime_priority: 10        # SCHED_FIFO priority while ACTIVE (0 = never; needs
                               #    CAP_SYS_NICE, else the normal priority)
  goal_id: 0                   # goal whose field gives the direction (modulation)
  input_timeout_s: 0.5         # s sim time: an older pose is not used
  period: 0.1                  # s sim time between iterations
  stall_s: 8.0                 # s sim time the distance left has not fallen by progress m
  progress: 0.3                #    (yielding under Give-Way does not count) before an attempt
  attempts: 3                  # per goal; then Navigation fails it as stuck
  back_off: 0.3                # m backwards first (along where the robot came from)
  back_speed: 0.2              # m/s
  back_s: 3.0                  # s at most backing off
  turn_speed: 1.0              # rad/s, turning in place to face the field's direction (first
  turn_tolerance: 0.15         #    attempt), then side_turn rad to its left, its right, ...
  turn_s: 4.0                  # s at most turning
  side_turn: 1.2               # rad
  guard_margin: 0.05           # m (at least robot.clearance): a turn in place is slowed or
                               #    stopped before a corner of a polygon comes this close to an
                               #    echo (navigation.footprint.guarded_turn, as VFF's)
  guard_reaction_s: 0.15       # s before braking the turn starts (an iteration + transport)
  memory_s: 3.0                # s: echoes that left the laser's view (sides, back) still count
  memory_cell: 0.05            #    for the guard this long (the robot is stuck: they stay put);
                               #    m, the grid of that memory
