# Paper task "rhythmic 3-D" (eq. 2): three DOFs with different baselines and amplitudes.
/**:
  ros__parameters:
    task:
      name: rhythmic_3d
      kind: rhythmic
      cost: amplitude          # the paper's eq. (2) (dmp_executor/cost_plugins.py)
      joint_names: [joint_x, joint_y, joint_z]
      baseline: [0.0, 0.5, -0.5]
      amplitude: [1.0, 0.6, 0.4]
      n_kernels: 10
      n_steps: 100
    lambda_init: 100.0
    # pibb-cma / pi2-cma bound Σ's eigenvalues relative to the largest (eigenvalue_floor_relative,
    # default 0.01) with a tiny absolute guard (eigenvalue_floor, default 1e-9·λ_init); the old absolute
    # floor of these tasks is `eigenvalue_floor: 0.01` with `eigenvalue_floor_relative: 0.0`.
