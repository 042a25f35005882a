# Support surfaces: each is a table top given by its top face (SI units).
floor:
  lateral_friction: 0.6
  restitution: 0.2

surfaces:
  table:
    top_centre: [0.0, 0.0, 0.74]   # the paper's Z ~ 0.74 of a die lying on it
    size: [0.6, 0.6]               # x length, y width
    thickness: 0.04
    tilt_rpy: [0.0, 0.0, 0.0]
    lateral_friction: 0.5          # lacquered wood
    restitution: 0.2
  inclined_table:
    top_centre: [0.0, 0.0, 0.74]
    size: [0.6, 0.6]
    thickness: 0.04
    tilt_rpy: [0.0, 0.7853981634, 0.0]   # 45 deg about y: the top falls towards +x
    lateral_friction: 1.2          # rubber mat: a die only stays on 45 deg if mu > 1
    restitution: 0.1
    rolling_friction: 0.002        # m; the soft mat absorbs tumbling (docs/experiments.md)
    spinning_friction: 0.002
