# An example of docs/explanation/forcing_and_goal_learning.md: a 2-joint reach whose elbow starts and
# ends at 0 (goal == start) but must lift to 0.3 rad at t = 0.4 s on the way, and whose shoulder goal
# is placed 0.2 rad short of where the cost wants the movement to end (1.0 rad).  The forcing is
# scaled as in Pastor et al. 2009 (task.forcing_scaling: pastor2009), which takes goal == start; the
# shoulder's goal is learned beside θ (task.learn_goal, PI²-SEQ's goal update), the elbow's stays
# (exploration 0).  The cost is the composable `terms`: smoothness, the via-point and the end.
#   python scripts/run_experiment.py --task config/hold_and_learn_goal_2d.yaml --variant pibb-cma --updates 60 \
#       --rollouts 10 --out runs/hold_and_learn_goal.json --overwrite
/**:
  ros__parameters:
    task:
      name: hold_and_learn_goal_2d
      kind: discrete
      cost: terms
      joint_names: [shoulder, elbow]
      start: [0.0, 0.0]              # rad
      goal: [0.8, 0.0]               # the elbow's goal is its start; the shoulder's is misplaced
      forcing_scaling: pastor2009    # K f unscaled, minus K (g − y0) x: θ in rad, any goal
      learn_goal: true
      goal_exploration: [0.05, 0.0]  # rad, standard deviation per joint (0: that goal stays)
      goal_exploration_decay: 0.9    # σ_g² ← 0.9 σ_g² per update (1: fixed)
      n_kernels: 8
      n_steps: 50                    # over duration 1.0 s
      cost_params:
        acceleration_weight: 1.0e-3  # 0.5·w·q̈ᵀq̈
        control_weight: 0.0
        via_weight: 1.0e+8           # ‖q(t_v) − q_v‖² at t_v
        via_point: [0.5, 0.3]
        via_time: 0.4
        goal_weight: 1.0e+8          # ‖q(T) − g‖² at the last step
        goal: [1.0, 0.0]
    lambda_init: 1.0
