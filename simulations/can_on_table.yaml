# The paper's Figure 1, scenario 1: a crisp can placed standing on a table.
# "Released in its current position it would likely fall over": a tall object
# tips when released tilted or dropped from high up, not only past the edge.
experiment: can_on_table
description: A crisp can held upright and released 1 cm above the centre of the table.
operator: release_on
object: crisp_can
target: table
frame: target          # x, y from the table top's centre, z the clearance above it
scene: [table]
size: middle
release: {x: 0.0, y: 0.0, z: 0.865, roll: 0.0, pitch: 0.0, yaw: 0.0}
max_time: 6.0          # s; a 23-25 cm can released tilted rocks on its rim back to upright for up to
                       # 4.4 s in Bullet (median 2.9 s): at 3 s 40 % of them were still moving
reduce_symmetry: true  # a can is a cylinder: tilts within the upright tolerance, a quarter turn of yaw
