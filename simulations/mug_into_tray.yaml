# A mug (pybullet_data's objects/mug.urdf) put into a tray (tray/traybox.urdf) on the table.
experiment: mug_into_tray
description: A mug held upright, released 1 cm above the floor of a tray standing on the table.
operator: drop_into
object: mug
target: tray
frame: target         # x, y from the tray floor's centre, z the clearance above it
scene: [table, tray]
size: middle
release: {x: 0.0, y: 0.0, z: 0.815, roll: 0.0, pitch: 0.0, yaw: 0.0}
max_time: 3.0
# The robot carries a mug upright (it is a container): the grasp holds it within
# this of the example's orientation about each axis.  The mug has no symmetry, so
# upright is its own +z up (docs/formats.md): upside down fails.
orientation_tolerance: 0.5
