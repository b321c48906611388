# Paper task "discrete 2-D" (eq. 1): a 2-DOF point-to-point movement through a via-point.
# The paper gives no values; these bend the path: x must be half-way while y stays low at 0.3 s.
# A ROS 2 params file: `--params-file config/discrete_2d.yaml` gives every node the task,
# and scripts/run_experiment.py reads the same file.
/**:
  ros__parameters:
    task:
      name: discrete_2d
      kind: discrete
      cost: via_point          # the paper's eq. (1) (dmp_executor/cost_plugins.py)
      joint_names: [joint_x, joint_y]
      start: [0.0, 0.0]        # y0 (m or rad)
      goal: [1.0, 1.0]         # g
      via_point: [0.5, 0.2]    # q_v
      via_time: 0.3            # t_v (s); a sample time t_i = (i+1)·T/N
      n_kernels: 10            # D
      n_steps: 100             # N, over duration 1.0 s
    lambda_init: 100.0         # Σ_init = λ_init·I, the only open parameter
