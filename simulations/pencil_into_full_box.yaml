# The paper's Figure 1, scenario 2: dropping a pencil into a holder that is
# already full.  Three pencils lean in the holder (put in tilted towards three of
# its corners, settled once, restored for every release); the released pencil must
# end inside and standing, and every pencil already there must stay where it was.
experiment: pencil_into_full_box
description: >-
  A pencil lowered upright into the free quarter of a pencil holder that already
  holds three leaning pencils, and released 1 cm above its floor.
operator: drop_into
object: pencil
target: box
frame: target          # x, y from the holder floor's centre, z the clearance above it
scene: [table, box]
clutter:
  - {object: pencil, name: pencil_a, container: box, position: [0.012, 0.012], roll: -0.15, pitch: 0.15}
  - {object: pencil, name: pencil_b, container: box, position: [0.012, -0.012], roll: 0.15, pitch: 0.15}
  - {object: pencil, name: pencil_c, container: box, position: [-0.012, 0.012], roll: -0.15, pitch: -0.15}
keep_others: true      # success also needs stays() of every pencil already there
size: middle
release: {x: -0.012, y: -0.012, z: 0.8415, roll: 0.0, pitch: 0.0, yaw: 0.0}
max_time: 3.0
reduce_symmetry: true
