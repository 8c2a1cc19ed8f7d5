# Every parameter of jde-nav, keyed by node. Units are given in the comments.
# Override a file with --params FILE (or JDE_PARAMS), one value with --param key=value.

runtime:
  dead_after_s: 0.2            # s: a schema whose liveliness token is gone is dead at once;
                               #    this bounds how long a missing describe reply is waited for
  arbitration_timeout_s: 0.5   # s, wall: a parent that does not answer keeps the old winner

simulator:
  {}

navigation:
  {}

build-gradient:
  robot_radius: 0.25           # m: cells closer than this to an occupied cell are impassable
  obstacle_influence: 1.0      # m: the obstacle field is zero beyond this distance from the
                               #    inflated obstacle boundary
  obstacle_peak: 0.5           # m (field units): obstacle field at the inflated boundary; keep it
                               #    below obstacle_influence so the field has no local minima
  stop_at_start: false         # true: the wave stops once it has passed the robot (as in the
                               #    paper); false: it fills the whole reachable map
  stop_margin: 2.0             # m: with stop_at_start, how far past the robot the wave goes on
  seed_radius: 3.0             # cells: cells this close to the goal (in line of sight) get the
                               #    exact Euclidean distance before the wave starts
  route_step: 0.5              # cells: step of the gradient descent that draws the route

follow-gradient:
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
  drive_control: true          # bound the change of V and W from one iteration to the next
  max_dv: 0.12                 # m/s per iteration (1.2 m/s² at 100 ms)
  max_dw: 0.4                  # rad/s per iteration

vff:
  period: 0.1                  # s, sim time between iterations
  security_front: 0.7          # m: security rectangle ahead of the robot centre
  security_back: 0.25          # m: behind the robot centre
  security_half_width: 0.35    # m: to each side of the robot centre
  window: 1.5                  # m: laser points farther than this do not repel
  repulsion_gain: 0.05         # per degree of scan: repulsion of one point at 1 m, relative to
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
  drive_control: true
  max_dv: 0.1                  # m/s per iteration
  max_dw: 0.4                  # rad/s per iteration
  clearance_stop: 0.3          # m: nearest laser point ahead at which V falls to v_close
  clearance_slow: 0.8          # m: nearest point ahead from which V is no longer reduced
  v_close: 0.05                # m/s: translation speed with an obstacle at clearance_stop
