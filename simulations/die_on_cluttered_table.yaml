# The world has changed (the paper's future work): a crisp can already stands on
# the table.  The die must land on the table top and leave the can where it was.
experiment: die_on_cluttered_table
description: A 10 mm die released 1 cm above the table, beside a standing crisp can.
operator: release_on
object: die
target: table
frame: world          # the paper's parameterisation (docs/experiments.md)
scene: [table]
clutter:
  - {object: crisp_can, surface: table, position: [0.12, 0.05]}
keep_others: true     # success also needs stays(crisp_can)
size: middle
release: {x: -0.1, y: -0.1, z: 0.755, roll: 0.0, pitch: 0.0, yaw: 0.0}
max_time: 3.0
