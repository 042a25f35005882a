# A Lego brick (pybullet_data's lego/lego.urdf) placed on the table of die_on_table.
experiment: lego_on_table
description: >-
  A 2x2 Lego brick held studs up and released 1 cm above the centre of the
  0.6 m x 0.6 m table.
operator: release_on
object: lego_brick
target: table
frame: target         # one region for every size: clearance, not the centre's height
scene: [table]
size: middle
release: {x: 0.0, y: 0.0, z: 0.7615, roll: 0.0, pitch: 0.0, yaw: 0.0}
max_time: 3.0
# The gripper holds the brick studs up (as in the example) within this many radians
# about each axis: the example ends upright, so a brick that lands on a side fails,
# and from a random orientation most do (docs/experiments.md, lego_on_table).
orientation_tolerance: 0.3
