# An example task the paper does not have: a 2-DOF reach from (0, 0) to (1, 1) in joint space
# that must pass around a forbidden region (a disc of radius 0.25 about (0.55, 0.45), which the
# straight path of θ = 0 crosses) and stay inside its joint limits.  The cost is the composable
# `terms` (dmp_executor/weighted_terms.py): the paper's smoothness and control terms, squared
# hinges beyond the position and speed limits (5 % margins), the forbidden region, and the goal
# at the end.  J* is not known for it: summaries show the cost alone.
#   python scripts/run_experiment.py --task config/reach_around_2d.yaml --variant pibb-cma --updates 300
#   python scripts/run_pipeline.py --task config/reach_around_2d.yaml --updates 300
/**:
  ros__parameters:
    task:
      name: reach_around_2d
      kind: discrete
      cost: terms
      joint_names: [shoulder, elbow]
      start: [0.0, 0.0]              # rad
      goal: [1.0, 1.0]
      n_kernels: 10
      n_steps: 100                   # over duration 1.0 s
      position_min: [-0.2, -0.2]     # the joint limits (also the robot executor's safety box)
      position_max: [1.1, 1.1]
      velocity_max: [4.0, 4.0]       # rad/s
      cost_params:
        acceleration_weight: 1000.0  # 0.5·w·q̈ᵀq̈, the paper's Q_e
        control_weight: 1.0          # 0.5·w·θᵀθ, the paper's R_e
        position_limit_weight: 1.0e+8
        position_margin: 0.05        # the hinge starts 0.05 rad inside the limits
        velocity_limit_weight: 1.0e+8
        velocity_margin: 0.2         # 5 % of velocity_max
        region_weight: 1.0e+8         # max(0, 1 + margin − ‖(q − c)/r‖)², every step
        region_center: [0.55, 0.45]
        region_radius: [0.25, 0.25]
        region_margin: 0.1
        goal_weight: 1.0e+8           # ‖q(T) − g‖² at the last step
    lambda_init: 100.0
