# Paper task "rhythmic 2-D" (eq. 2): a 3 Hz oscillation (ω = 6π) about the baseline g with
# amplitude A per DOF: maximum g + A/2 at phase 0, minimum g − A/2 at phase π, never outside.
/**:
  ros__parameters:
    task:
      name: rhythmic_2d
      kind: rhythmic
      cost: amplitude          # the paper's eq. (2) (dmp_executor/cost_plugins.py)
      joint_names: [joint_x, joint_y]
      baseline: [0.0, 0.0]     # g
      amplitude: [1.0, 0.5]    # A (peak to peak)
      n_kernels: 10
      n_steps: 100
    lambda_init: 100.0
    # pibb-cma / pi2-cma bound Σ's eigenvalues relative to the largest (eigenvalue_floor_relative,
    # default 0.01) with a tiny absolute guard (eigenvalue_floor, default 1e-9·λ_init); the old absolute
    # floor of these tasks is `eigenvalue_floor: 0.01` with `eigenvalue_floor_relative: 0.0`.
