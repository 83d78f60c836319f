# The paper's scenarios (Section 8) for every controller, over the uncertainty of the link
# estimate around the paper's 0.9 (docs/benchmark.md):
#   tdbs benchmark paper --samples 20 --jobs 2
# SI units throughout: errors in m, gains in the units of their controller keys
# (docs/configuration.md).
description: >-
  Simulations 1 and 2 of the paper (the Table 2 circle) and the circle through the
  singularity, every controller on the same samples of the link estimate.
controllers: [law34, law36, computed_torque, jacobian_transpose_pd, joint_pid, tdc,
              tde_asmc, adrc, stsmc, adaptive]
# the matched gains of docs/comparison.md: the TDC law's boundary-layer dynamics
# (k_d = μ + ρ/σ = 60 1/s, k_p = μρ/σ = 500 1/s²) given to every controller
gains:
  law34: {mu: 10.0, sigma: 0.1, rho: 5.0}                 # [1/s], [m/s], [m/s²]
  law36: {mu: 10.0, sigma: 0.1, rho: 5.0}
  computed_torque: {kp: 500.0, kd: 60.0}                  # [1/s²], [1/s]
  jacobian_transpose_pd: {kp: 8000.0, kd: 1000.0}         # [N/m], [N·s/m]
  joint_pid: {kp: 30000.0, ki: 300000.0, kd: 300.0}       # [V/rad], [V/(rad·s)], [V·s/rad]
  # the literature's competitors (docs/comparison.md), each from the same μ, σ, ρ
  tdc: {kp: 500.0, kd: 60.0}                              # [1/s²], [1/s]
  tde_asmc: {kp: 500.0, kd: 60.0, alpha: 0.02, epsilon: 0.01}   # [1/s²], [1/s], [s²], [m/s]
  adrc: {omega_c: 22.4, omega_o: 112.0}                   # [rad/s]: √(μρ/σ), 5 ω_c
  stsmc: {c: 10.0, perturbation_rate: 20.0}               # [1/s], L [m/s³]
  adaptive: {surface_gain: 10.0, k_s: 50.0, adaptation: 1.0}    # Λ [1/s], ρ/σ [1/s], γ [-]
samples: 20                     # per cell; --samples overrides
seed: 0                         # sample i of every scenario: numpy rng([seed, i])
level: 0.05                     # family-wise level of each scenario's paired tests (Holm)
# the link estimate / true factors, as configs/elbow_montecarlo.yaml draws them; the paper
# takes all four at 0.9
uncertainty:
  uncertainty.kinematics: {distribution: uniform, low: 0.85, high: 1.05}
  uncertainty.mass: {distribution: normal, mean: 0.9, std: 0.1, low: 0.6, high: 1.2}
  uncertainty.com: {distribution: uniform, low: 0.8, high: 1.1}
  uncertainty.inertia: {distribution: normal, mean: 0.9, std: 0.1, low: 0.6, high: 1.2}
scenarios:
  circle:
    description: >-
      Simulations 1 and 2 (Figures 2-7): the Table 2 circle, 10 s, 150 V, the disturbance of
      Eq. (45). The two simulations differ only in the law (34 or 36), which is the
      benchmark's other axis.
    config: elbow
  singular_circle:
    description: >-
      The circle through the stretched-out singularity at t = 5 s (Section 8's remark on
      law 36): an inverse Jacobian meets a singular Ĵ.
    config: elbow_singular
tune:
  trials: 0                     # --tune-trials N: every entry's gains by tdbs tune, N trials
  objective: late               # the max error after the transient, no period at the limit
  seed: 0
  scenario: circle              # the nominal scenario the gains are tuned on
  robust: 0                     # --tune-robust N: each trial over N held-out samples too
