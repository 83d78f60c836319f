# Simulation 1 of the paper (law 34, links estimated at 0.9) with the sensors of a real arm
# and a low-pass filter on the time-delay estimate. docs/sensors.md measures each loss alone;
# this is its last row, "all + filter on ĥ" (seed 0). SI units throughout; every key in docs/configuration.md.
robot: ../robots/elbow

uncertainty: {kinematics: 0.9, mass: 0.9, com: 0.9, inertia: 0.9}

controller:
  type: tdc_backstepping
  jacobian: inverse             # law (34)
  velocity: measured            # Ẋ from the vision sensor (here: differences of its frames)
  mu: 10.0                      # μ [1/s]
  sigma: 0.1                    # σ [m/s]
  rho: 5.0                      # ρ [m/s²]
  period: 0.001                 # λ [s]
  tde_filter:                   # not in the paper: without it the voltages saturate 31 % of
    cutoff: 100.0               #   the periods (docs/sensors.md); cut-off [Hz]
    order: 1
    input: estimate             # filter ĥ of Eq. (8) as a whole, not q̈ alone

sensors:
  encoder:
    counts_per_rev: 4096        # a 1024-line encoder, quadrature-decoded, on the motor:
    side: motor                 #   2π r / 4096 = 15.3 µrad at the joint (r = 0.01)
  joint_velocity: difference    # q̇ = (q_k − q_{k−1}) / λ of the encoder readings
  vision:
    noise: 0.0001               # [m], standard deviation of each axis of X
    rate: 250.0                 # [Hz] frames per second (every 4th control period)
    latency: 0.004              # [s]
    velocity: difference        # Ẋ from successive frames
  seed: 0

trajectory:                     # Table 2
  type: circle
  center: [0.95, 0.95]          # [m]
  radius: 0.05                  # [m]
  omega: -3.0                   # [rad/s]
  phase: 1.5707963267948966     # [rad]

simulation:
  duration: 10.0                # [s]
  initial:
    q_guess: [1.6, -1.6]        # [rad], the elbow-up branch (see configs/elbow.yaml)
