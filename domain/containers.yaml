# Open containers standing on a surface (SI units).
containers:
  box:
    inner: [0.05, 0.05, 0.14]      # inner length, width, depth: a pencil holder
    wall: 0.004
    stands_on: table
    position: [0.0, 0.0]           # centre on the surface, in world x, y
    lateral_friction: 0.5
    restitution: 0.1
  tray:
    # pybullet's tray: a 0.6 m square floor and four walls leaning outwards.  Its cavity
    # (the inscribed box, docs/formats.md) is derived from the file's collision boxes.
    urdf: pybullet_data:tray/traybox.urdf
    position: [0.0, 0.0, 0.74375]  # the file's floor reaches 5 mm below its origin (x 0.75)
    scale: 0.75                    # 0.45 m square outside, cavity 0.30 m square, 8.4 cm deep
    stands_on: table
    lateral_friction: 0.5          # moulded plastic
    restitution: 0.1
