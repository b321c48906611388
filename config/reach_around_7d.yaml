# An example with a robot of more than three joints: the 7-DOF arm of
# src/sim_robot/sim_robot/models/arm_7dof.xml (standing in gravity) moves its hand from
# (0.148, -0.134, 0.783) m to (0.396, 0.265, 0.516) m in 1 s.  The joint-space movement of θ = 0
# takes the hand through a forbidden sphere (radius 0.06 m about (0.42, 0.03, 0.64)); the cost asks
# for the hand inside it, nearer the base, at a via-point (0.30, 0.10, 0.64) at 0.2 s, at its goal
# at the end, the hand, the elbow (link_4) and wrist (link_6) bodies and 3 points on each link
# between them out of the sphere with a 2 cm margin, and the hand no faster than 3 m/s.  The
# task-space terms are computed by the arm's forward kinematics (robot_model.kinematics) from the
# joint positions, simulated or measured; the joint limits come from the model.  The control weight
# is small: a joint's forcing is scaled by its goal − start, so moving the hand by centimetres
# needs θ of some hundreds.
#   python scripts/run_experiment.py --task config/reach_around_7d.yaml --variant pibb-cma --updates 100
#   python scripts/run_pipeline.py --task config/reach_around_7d.yaml --robot sim --updates 100
/**:
  ros__parameters:
    task:
      name: reach_around_7d
      kind: discrete
      cost: terms
      robot_model: ../src/sim_robot/sim_robot/models/arm_7dof.xml   # relative to this file
      joint_names: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6, joint_7]
      start: [-0.6, 0.9, 0.4, 1.6, 0.4, 0.5, 0.4]       # rad; the hand at (0.148, -0.134, 0.783) m
      goal: [0.6, 1.4, -0.4, 1.0, -0.4, 1.0, -0.4]     # the hand at (0.396, 0.265, 0.516) m
      n_kernels: 10
      n_steps: 100                   # over duration 1.0 s
      cost_params:
        acceleration_weight: 1.0     # 0.5·w·q̈ᵀq̈
        control_weight: 0.001        # 0.5·w·θᵀθ
        position_limit_weight: 1.0e+8  # the model's joint ranges, 0.05 rad inside
        position_margin: 0.05
        hand_frame: hand             # the site at the tip of link_7
        hand_goal_weight: 1.0e+8     # ‖p(T) − x_g‖² (m²)
        hand_goal: [0.396, 0.265, 0.516]  # = the hand at task.goal
        hand_via_weight: 1.0e+8      # ‖p(t_v) − x_v‖² at t_v
        hand_via_point: [0.30, 0.10, 0.64]
        hand_via_time: 0.2
        obstacle_weight: 1.0e+8      # Σ max(0, margin − d)² over the checked points
        obstacle_shape: sphere
        obstacle_center: [0.42, 0.03, 0.64]
        obstacle_radius: 0.06
        obstacle_margin: 0.02
        obstacle_frames: "link_4, link_6"
        obstacle_link_points: 3
        hand_speed_weight: 1.0e+4    # max(0, ‖ṗ‖ − 3 m/s)²
        hand_speed_max: 3.0
    lambda_init: 100.0
