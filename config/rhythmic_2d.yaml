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
    # pibb-cma / pi2-cma: lower bound of Σ's eigenvalues.  The rhythmic costs are ~30x stiffer
    # relative to J* (trace of the Hessian / J*) than the discrete ones, so the exploration that
    # must remain costs more here: 0.01 instead of the default 1e-3·λ_init = 0.1 (bench/README.md).
    eigenvalue_floor: 0.01
