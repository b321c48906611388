# Paper task "discrete 3-D" (eq. 1): a 3-DOF point-to-point movement through a via-point at 0.3 s.
/**:
  ros__parameters:
    task:
      name: discrete_3d
      kind: discrete
      cost: via_point          # the paper's eq. (1) (dmp_executor/cost_plugins.py)
      joint_names: [joint_x, joint_y, joint_z]
      start: [0.0, 0.0, 0.0]
      goal: [1.0, 0.5, 0.8]
      via_point: [0.3, 0.7, 0.2]
      via_time: 0.3
      n_kernels: 10
      n_steps: 100
    lambda_init: 100.0
