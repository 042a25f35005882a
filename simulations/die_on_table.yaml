# Experiment 1 of the paper: a die placed on a table.
experiment: die_on_table
description: A 10 mm die released 1 cm above the centre of a 0.6 m x 0.6 m table.
operator: release_on
object: die
target: table
frame: target         # one region for every size: clearance, not the centre's height (docs/experiments.md)
scene: [table]
size: middle
release: {x: 0.0, y: 0.0, z: 0.755, roll: 0.0, pitch: 0.0, yaw: 0.0}
max_time: 3.0
