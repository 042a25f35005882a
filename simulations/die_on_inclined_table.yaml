# Experiment 2 of the paper: a die placed on a table whose top is tilted 45 degrees.
experiment: die_on_inclined_table
description: >-
  A 10 mm die placed 1 mm above the centre of the inclined top, one face on the
  slope and a corner pointing downhill (a cube tipping over an edge is exactly
  at its limit at 45 degrees; over a corner it is stable).
operator: release_on
object: die
target: inclined_table
frame: world          # the paper's parameterisation (docs/experiments.md)
scene: [inclined_table]
size: middle
# orientation = tilt (pitch 45 deg) composed with a 45 deg turn about the slope normal
release: {x: 0.004243, y: 0.0, z: 0.744243, roll: 0.615480, pitch: 0.523599, yaw: 0.955317}
max_time: 3.0
# The gripper holds the die face-parallel to the slope, corner downhill (as in the
# example), within this many radians about each axis: a die dropped in a random
# orientation on a 45 degree slope practically never stays (docs/experiments.md).
orientation_tolerance: 0.1
