# Simulation 1 of the paper on the MuJoCo plant, with a wall the tip runs into: the law's
# behaviour when the arm touches something its model does not have (docs/engines.md).
# Law (34), links estimated at 0.9, as configs/elbow.yaml; the circle X_d reaches x = 1.0 m,
# the wall's face is at x = 0.985 m and the tip is a sphere of 10 mm: for part of each lap
# the tip is pressed against the wall. SI units; every key: docs/configuration.md.
robot: ../robots/elbow          # folder with robot.yaml (relative to this file)

uncertainty:                    # estimate / true factors [-]; Section 7: links at 0.9
  kinematics: 0.9
  mass: 0.9
  com: 0.9
  inertia: 0.9

plant:
  engine: mujoco                # the true plant in MuJoCo (pip install ".[mujoco]")
  joint_limits: true            # the URDF's limits as constraints (never reached here)
  obstacle:                     # a box: the wall
    center: [1.035, 0.95, 0.0]  # [m]: its face at x = 1.035 - 0.05 = 0.985 m
    half_size: [0.05, 0.5, 0.5] # [m]
    tip_radius: 0.01            # [m]: the sphere at the task frame that touches it

controller:
  type: tdc_backstepping
  jacobian: inverse             # law (34)
  velocity: measured
  mu: 10.0                      # μ [1/s]
  sigma: 0.1                    # σ [m/s]
  rho: 5.0                      # ρ [m/s²]
  period: 0.001                 # λ [s]

trajectory:                     # Table 2
  type: circle
  center: [0.95, 0.95]          # [m]
  radius: 0.05                  # [m]
  omega: -3.0                   # [rad/s]
  phase: 1.5707963267948966     # [rad]: X_d(0) = (0.95, 1.0) m

simulation:
  duration: 5.0                 # [s]
  initial:
    q_guess: [1.6, -1.6]        # [rad]: the q2 < 0 branch, as Simulation 1
  tolerance: 0.05               # [m]: the wall keeps the tip up to 25 mm off the circle
