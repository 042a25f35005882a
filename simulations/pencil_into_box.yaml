# Experiment 3 of the paper: a pencil placed standing into an open box.
experiment: pencil_into_box
description: A pencil lowered upright into a pencil holder and released 1 cm above its floor.
operator: drop_into
object: pencil
target: box
frame: target         # x, y from the holder floor's centre, z the clearance above it
scene: [table, box]
size: middle
release: {x: 0.0, y: 0.0, z: 0.8415, roll: 0.0, pitch: 0.0, yaw: 0.0}
max_time: 3.0
reduce_symmetry: true            # the paper's experiment 3: orientation limits by symmetry
