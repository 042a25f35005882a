# Physics parameters shared by every experiment (SI units).
# The choices and the fidelity study behind them: docs/experiments.md.
physics:
  gravity: [0.0, 0.0, -9.81]
  solver_iterations: 10         # enough for resting dice: labels match 200 iterations (docs/experiments.md)
  # Integration step by the object's largest extent: Bullet barely resolves a
  # 5 mm die at 1/240 s (it sinks into the table and tumbles too little).
  # Three tiers, the coarsest steps within the noise of 1/8000 s (fidelity study).
  time_steps:
    - {up_to_extent: 0.0075, step: 0.00025}   # 5 mm die
    - {up_to_extent: 0.0125, step: 0.0005}    # 10 mm die
    - {up_to_extent: .inf, step: 0.001}       # 15 mm die, pencil, crisp can
  collision_margin: 0.0002     # m, per dynamic body; Bullet's default is 1 mm
  contact_tolerance: 0.001     # m, contact points closer than this count as touching
  rest:
    speed: 0.005               # m/s, maximum point speed |v| + |w| * half diagonal
    window: 0.05               # s, the speed must stay below for this long
  max_time: 3.0                # s, a release not at rest by then timed out
  upright_tolerance: 0.5236    # rad (30 deg), main axis against the vertical
  support_normal: 0.5          # cos of the largest support slope (60 deg) for on/2
  stay_tolerance: 0.005        # m another object may move and still stay where it was
