# Beyond the paper: the scenarios where controllers differ (docs/benchmark.md):
#   tdbs benchmark beyond --samples 20 --jobs 2
# SI units throughout.
description: >-
  The Monte Carlo uncertainty of elbow_montecarlo, a 2 kg payload, one picked up at t = 5 s,
  a 60 V amplifier, encoders and vision, a 6-D pose task on the UR5, armature inductance
  (L/R = 1 ms) and a command one period late.
controllers: [law34, law36, computed_torque, jacobian_transpose_pd, joint_pid, tdc,
              tde_asmc, adrc, stsmc, adaptive]
gains:                          # the matched gains of docs/comparison.md (see suites/paper.yaml)
  law34: {mu: 10.0, sigma: 0.1, rho: 5.0}
  law36: {mu: 10.0, sigma: 0.1, rho: 5.0}
  computed_torque: {kp: 500.0, kd: 60.0}
  jacobian_transpose_pd: {kp: 8000.0, kd: 1000.0}
  joint_pid: {kp: 30000.0, ki: 300000.0, kd: 300.0}
  # the literature's competitors (docs/comparison.md), each from the same μ, σ, ρ
  tdc: {kp: 500.0, kd: 60.0}                              # [1/s²], [1/s]
  tde_asmc: {kp: 500.0, kd: 60.0, alpha: 0.02, epsilon: 0.01}   # [1/s²], [1/s], [s²], [m/s]
  adrc: {omega_c: 22.4, omega_o: 112.0}                   # [rad/s]: √(μρ/σ), 5 ω_c
  stsmc: {c: 10.0, perturbation_rate: 20.0}               # [1/s], L [m/s³]
  adaptive: {surface_gain: 10.0, k_s: 50.0, adaptation: 1.0}    # Λ [1/s], ρ/σ [1/s], γ [-]
samples: 20
seed: 0
level: 0.05
# the link estimate, as in suites/paper.yaml; a scenario's own uncertainty replaces it
uncertainty:
  uncertainty.kinematics: {distribution: uniform, low: 0.85, high: 1.05}
  uncertainty.mass: {distribution: normal, mean: 0.9, std: 0.1, low: 0.6, high: 1.2}
  uncertainty.com: {distribution: uniform, low: 0.8, high: 1.1}
  uncertainty.inertia: {distribution: normal, mean: 0.9, std: 0.1, low: 0.6, high: 1.2}
scenarios:
  montecarlo:
    description: every estimate factor, the tool, the actuators, a payload up to 3 kg and up
      to twice the disturbance (configs/elbow_montecarlo.yaml's 14 sampled keys)
    config: elbow_montecarlo
    uncertainty: config
  payload:
    description: an unmodelled 2 kg payload at the tip from the start
    config: elbow
    set: {payload.mass: 2.0}    # [kg]
  sensors:
    description: a 4096-count motor encoder, q̇ by differences, vision at 250 Hz with 0.1 mm
      noise and 4 ms latency (configs/elbow_sensors.yaml; its TDE filter for law 34/36)
    config: elbow_sensors
  pose:
    description: 6-D pose task on the UR5 (position and orientation, 48 V drives)
    config: ur5
  payload_pickup:
    description: an unmodelled 2 kg payload picked up at the tip at t = 5 s (the true
      plant's dynamics change then)
    config: elbow
    set: {payload.mass: 2.0, payload.pickup_time: 5.0}   # [kg], [s]
  limit_60V:
    description: the true amplifier clips at 60 V instead of the actuator file's 150 V (the
      law's model keeps 150 V and is told what was applied, Eq. 8)
    config: elbow
    set: {plant.u_max: 60.0}                              # [V]
  # Beyond Eq. (46) (docs/beyond.md): the drives the paper leaves out, on the true plant only
  inductance:
    description: armature inductance, L/R = 1 ms on both drives (R = 1 ohm)
    config: elbow
    set: {plant.actuators.all.inductance: 1.0e-3}    # [H]
  delay:
    description: every command applied one control period late (a bus or driver's delay)
    config: elbow
    set: {plant.actuators.all.delay: 1}              # [control periods]
  # a compliant gear is left out: above the law's stiffness margin (1.4e7 N·m/rad, tdbs
  # check) its plant costs 100x the rigid one's a period (docs/beyond.md, performance.md)
tune:
  trials: 0
  objective: late
  seed: 0
  scenario: montecarlo
  robust: 0                     # --tune-robust N: each trial over N held-out samples too
