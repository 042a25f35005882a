# The physical uncertainty an experiment opts into with `uncertainty: default`
# (docs/experiments.md).  A number h means the interval [-h, h], [lo, hi] any
# interval; friction and density are relative (value * (1 + u)), the rest absolute.
uncertainty:
  target_friction: 0.2          # a table's friction is known to +-20 % at best
  target_restitution: 0.05
  object_friction: 0.2
  object_restitution: 0.05
  object_density: 0.05
  position: 0.002               # m per axis: millimetres of placing error
  orientation: 0.035            # rad per axis (2 deg)
  linear_velocity: 0.02         # m/s per axis: the gripper opens with a small jerk
  angular_velocity: 0.3         # rad/s per axis
