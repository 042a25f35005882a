# Objects a robot releases; sizes are the actual (middle) object (SI units).
objects:
  die:
    shape: box
    size: [0.01, 0.01, 0.01]       # full extents
    symmetry: cube                 # any face down is the same die
    density: 1190                  # acrylic
    lateral_friction: 1.0          # Bullet multiplies the two bodies' coefficients
    restitution: 0.5
    rolling_friction: 0.0001       # m; damps Bullet's endless contact jitter
    spinning_friction: 0.0001
  pencil:
    shape: cylinder
    radius: 0.0035
    length: 0.175
    symmetry: cylinder
    density: 650                   # cedar wood with graphite core
    lateral_friction: 1.0
    restitution: 0.3
    rolling_friction: 0.001        # m; below this a pencil standing on its end rocks for seconds in Bullet
    spinning_friction: 0.001
  crisp_can:
    shape: cylinder
    radius: 0.0375
    length: 0.23
    symmetry: cylinder
    density: 200                   # a 0.2 kg can of crisps
    lateral_friction: 1.0
    restitution: 0.2
    rolling_friction: 0.002        # m; below this a can standing on its end rocks for seconds in Bullet
    spinning_friction: 0.002
  ketchup_bottle:
    shape: cylinder
    radius: 0.03
    length: 0.2
    symmetry: cylinder
    density: 1000                  # a full plastic bottle of ketchup, 0.57 kg
    lateral_friction: 0.8
    restitution: 0.2
    rolling_friction: 0.002        # m; as the can: damps Bullet's rocking of an end face
    spinning_friction: 0.002
  lego_brick:
    shape: mesh
    file: pybullet_data:lego/lego.urdf   # its collision is a 32 x 32 x 23 mm box (the URDF's)
    symmetry: none                       # studs on one side only (the URDF's box has them not)
    mass: 0.0023                         # kg, a 2x2 brick of ABS
    lateral_friction: 0.6
    restitution: 0.3
    rolling_friction: 0.0001
    spinning_friction: 0.0001
  mug:
    shape: mesh
    file: pybullet_data:objects/mug.urdf # collision: mug_col.obj, a cup and five handle pieces
    symmetry: none                       # the handle
    mass: 0.35                           # kg, a ceramic mug
    lateral_friction: 0.8
    restitution: 0.2
    rolling_friction: 0.002              # as the can: damps Bullet's rocking of a rim
    spinning_friction: 0.002
