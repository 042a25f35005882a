# How far the release limits reach beyond the target, so that failures are
# sampled too (SI units).  The rules that use them: sbaes/logic/programs/limits.lp.
limits:
  edge_margin: 0.1          # m past a surface's edge, on every side
  container_margin: 0.01    # m past a container's inner walls (the rim: its failures are sampled)
  container_clearance: 0.05 # m above the rim: into a container the robot lowers, not drops
