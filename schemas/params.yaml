# The navigation schemas' parameters, keyed by node, units in the comments.

navigation:
  period: 0.2                  # s, sim time between iterations (paper: 200 ms)
  goal_x: 0.0                  # m, world frame: the destination (modulation parameter)
  goal_y: 0.0                  # m
  goal_id: 0                   # >= 1: a new value is a new goal, even at the same place; 0 = none
  proximity_threshold: 0.4     # m: the goal is reached (preconditions stop holding) this close
  stuck_timeout_s: 20.0        # s sim time: failure "stuck" when distance_left has not fallen
  stuck_progress: 0.5          #    by stuck_progress m within stuck_timeout_s
  goal_timeout_s: 300.0        # s sim time from the goal to failure "timeout"
  plan_timeout_s: 30.0         # s WALL time allowed to capture the map and build the field
                               #    (computing costs wall time at any sim rate)
  map_timeout_s: 2.0           # s wall: wait for one reply of the map query
  planner: build-gradient      # perceptive child that builds the distance field
  drivers: follow-gradient,vff # actuation children woken once the field is built
  priority: vff,follow-gradient  # arbitration: the first READY of this list wins
  default_driver: follow-gradient  # arbitration winner when no child is READY
  trace_dir: traces            # directory of the run traces (npz + png), relative to the cwd
  settle_s: 3.0                # s sim time: after the outcome keep recording the pose until the
                               #    robot stops (speed < settle_speed), at most this long
  settle_speed: 0.02           # m/s

build-gradient:
  period: 0.1                  # s, sim time between checks for a new goal (perceptive)
  goal_x: 0.0                  # m, world frame: destination (modulation from Navigation)
  goal_y: 0.0                  # m
  goal_id: 0                   # goal the field is built for (modulation); 0 = none
  map_timeout_s: 2.0           # s wall: wait for one reply of the map query
  robot_radius: 0.35           # m: cells closer than this to an occupied cell are impassable
                               #    (the robot's 0.25 m plus a 0.1 m margin at door corners)
  obstacle_influence: 0.6      # m: the obstacle field is zero beyond this distance from the
                               #    inflated obstacle boundary (about a quarter of the
                               #    inflated corridor: a flat valley floor, no zigzag)
  obstacle_peak: 0.5           # m (field units): obstacle field at the inflated boundary; keep it
                               #    below obstacle_influence so the field has no local minima
  stop_at_start: false         # true: the wave stops once it has passed the robot (as in the
                               #    paper); false: it fills the whole reachable map
  stop_margin: 2.0             # m: with stop_at_start, how far past the robot the wave goes on
  seed_radius: 3.0             # cells: cells this close to the goal (in line of sight) get the
                               #    exact Euclidean distance before the wave starts
  route_step: 0.5              # cells: step of the gradient descent that draws the route

follow-gradient:
  goal_id: 0                   # goal whose field is followed (modulation from Navigation)
  input_timeout_s: 0.5         # s sim time: an older pose is not used (the robot brakes)
  period: 0.1                  # s, sim time between iterations
  vicinity: 5                  # cells: side of the window searched for the lowest field value
                               #    (3 or 5)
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
  goal_id: 0                   # goal whose field attracts (modulation from Navigation)
  input_timeout_s: 0.5         # s sim time: an older scan or pose is not used (preconditions
                               #    false, the robot brakes)
  period: 0.1                  # s, sim time between iterations
  security_front: 1.2          # m: security rectangle ahead of the robot centre (> the stop
                               #    from 1.8 m/s at 2.5 m/s²: 0.65 m, + radius + latency)
  security_back: 0.25          # m: behind the robot centre
  security_half_width: 0.32    # m: to each side of the robot centre (radius + 0.07 m)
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
  robot_radius: 0.25           # m: the robot's real radius (for the speed guard)
  guard_margin: 0.08           # m: the speed guard keeps the robot's edge this far from echoes
  guard_decel: 2.0             # m/s²: braking the guard counts on (the base brakes at 2.5)
  guard_reaction_s: 0.15       # s: an iteration (0.1 s) plus transport before braking starts
  way_half_width: 0.25         # m: an echo within this of the line along the attraction (up to
                               #    window) blocks the way: VFF detours round it; otherwise the
                               #    walls only centre the robot (doors, the narrow passage)

# Allowed values (format: jde_runtime/params.yaml): a --param outside them is refused, a
# modulation outside them (e.g. from a parent) is logged and ignored.
ranges:
  navigation:
    period: 0.01..10 s
    goal_x: -1000000..1000000 m
    goal_y: -1000000..1000000 m
    goal_id: 0..1000000000000
    proximity_threshold: 0.01..100 m
    stuck_timeout_s: 0.1..1000000000 s
    stuck_progress: 0..1000 m
    goal_timeout_s: 0.1..1000000000 s
    plan_timeout_s: 0.1..3600 s
    map_timeout_s: 0.01..600 s
    settle_s: 0..3600 s
    settle_speed: 0..10 m/s
  build-gradient:
    period: 0.01..10 s
    goal_x: -1000000..1000000 m
    goal_y: -1000000..1000000 m
    goal_id: 0..1000000000000
    map_timeout_s: 0.01..600 s
    robot_radius: 0..10 m
    obstacle_influence: 0.001..100 m
    obstacle_peak: 0..100 m
    stop_margin: 0..1000 m
    seed_radius: 1..30 cells
    route_step: 0.01..1 cells
  follow-gradient:
    goal_id: 0..1000000000000
    input_timeout_s: 0.001..3600 s
    period: 0.01..10 s
    vicinity: 3|5 cells
    v_max: 0..10 m/s
    v_near: 0..10 m/s
    w_max: 0..20 rad/s
    w_gain: 0..100 1/s
    angle_ok: 0..3.14159 rad
    angle_stop: 0..3.14159 rad
    angle_linear: 0..3.14159 rad
    angle_saturate: 0.001..3.14159 rad
    slow_distance: 0..1000 m
    max_dv: 0.001..10 m/s
    max_dw: 0.001..20 rad/s
  vff:
    goal_id: 0..1000000000000
    input_timeout_s: 0.001..3600 s
    period: 0.01..10 s
    security_front: 0..100 m
    security_back: 0..100 m
    security_half_width: 0..100 m
    window: 0.01..100 m
    vicinity: 3|5 cells
    repulsion_gain: 0..1000
    v_max: 0..10 m/s
    v_near: 0..10 m/s
    w_max: 0..20 rad/s
    w_gain: 0..100 1/s
    angle_ok: 0..3.14159 rad
    angle_stop: 0..3.14159 rad
    angle_linear: 0..3.14159 rad
    angle_saturate: 0.001..3.14159 rad
    slow_distance: 0..1000 m
    max_dv: 0.001..10 m/s
    max_dw: 0.001..20 rad/s
    clearance_stop: 0..100 m
    clearance_slow: 0.001..100 m
    v_close: 0..10 m/s
    memory_s: 0..60 s
    memory_cell: 0.001..10 m
    hold_s: 0..60 s
    robot_radius: 0..10 m
    guard_margin: 0..10 m
    guard_decel: 0.01..100 m/s²
    guard_reaction_s: 0..10 s
    way_half_width: 0.001..10 m
