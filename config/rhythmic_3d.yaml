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
    # pibb-cma / pi2-cma: lower bound of Σ's eigenvalues.  The rhythmic costs are ~30x stiffer
    # relative to J* (trace of the Hessian / J*) than the discrete ones, so the exploration that
    # must remain costs more here: 0.01 instead of the default 1e-3·λ_init = 0.1 (bench/README.md).
    eigenvalue_floor: 0.01
