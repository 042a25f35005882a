# The robot: what it can grasp and where it can release (SI units).
robot:
  name: care_o_bot_3
  # Largest bounding-box extent the gripper holds, per shape; the smallest and
  # largest graspable objects of a shape are the small and large size categories.
  graspable:
    box: [0.005, 0.015]
    cylinder: [0.12, 0.25]
    lego_brick: [0.016, 0.064]     # a 1x1 to a 4x4 brick's footprint
    mug: [0.08, 0.14]              # an espresso cup to a large mug (height or handle span)
  release_clearance: [0.0, 0.3]    # m above the target's top, lowest point of the object
  workspace:                       # reachable release positions of the object's centre
    x: [-0.45, 0.45]
    y: [-0.45, 0.45]
    z: [0.6, 1.3]
