# Open containers standing on a surface (SI units).
containers:
  box:
    inner: [0.05, 0.05, 0.14]      # inner length, width, depth: a pencil holder
    wall: 0.004
    stands_on: table
    position: [0.0, 0.0]           # centre on the surface, in world x, y
    lateral_friction: 0.5
    restitution: 0.1
