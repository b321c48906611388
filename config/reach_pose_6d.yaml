# Reaching a tool pose with a 6-joint industrial arm (src/sim_robot/sim_robot/models/arm_ur6.xml, the
# UR5's shape, standing in gravity): the tool (the site "tool", its z axis the approach axis) goes
# from its start, tilted 30° from vertical at (0.325, -0.102, 0.299) m, to (0.45, 0.35, 0.15) m
# pointing straight down, in 1 s.  The goal is a pose: task.goal is not given, the inverse kinematics
# on the arm's model (robot_model.inverse_kinematics, mink) solves it within the joint limits from the
# start, before anything runs (an unreachable pose: exit 2).  The joint-space movement of θ = 0 takes
# the tool through a box (half sizes 4 × 4 × 8 cm about (0.47, 0.08, 0.20) m); the cost asks for the
# tool at a via-point above it at 0.2 s, the tool, the wrist and 3 points on the link
# between them out of the box with a 2 cm margin, the tool axis within 34° of straight down all the
# way, and at the end the tool at its goal position and pointing down.
#   python scripts/run_experiment.py --task config/reach_pose_6d.yaml --variant pibb-cma --updates 100
#   python scripts/run_pipeline.py --task config/reach_pose_6d.yaml --robot sim --updates 100
/**:
  ros__parameters:
    task:
      name: reach_pose_6d
      kind: discrete
      cost: terms
      robot_model: ../src/sim_robot/sim_robot/models/arm_ur6.xml   # relative to this file
      joint_names: [shoulder_pan, shoulder_lift, elbow, wrist_1, wrist_2, wrist_3]
      start: [-0.9, -1.9, 1.9, -1.2, -1.2, 0.3]    # rad; the tool at (0.325, -0.102, 0.299) m
      pose_frame: tool                 # the goal is this frame's pose (inverse kinematics gives task.goal)
      goal_position: [0.45, 0.35, 0.15]  # m
      goal_direction: [0.0, 0.0, -1.0]   # the tool axis points down ...
      tool_axis: [0.0, 0.0, 1.0]         # ... the tool axis being the frame's z axis
      n_kernels: 10
      n_steps: 100                   # over duration 1.0 s
      cost_params:
        acceleration_weight: 1.0     # 0.5·w·q̈ᵀq̈
        control_weight: 0.001        # 0.5·w·θᵀθ
        position_limit_weight: 1.0e+8  # the model's joint ranges, 0.05 rad inside
        position_margin: 0.05
        hand_frame: tool             # = task.pose_frame: the goal terms default to the task's pose
        hand_goal_weight: 1.0e+8     # ‖p(T) − x_g‖² (m²), x_g = task.goal_position
        hand_orientation_weight: 1.0e+6  # φ(T)² (rad²), the tool axis to task.goal_direction
        hand_via_weight: 1.0e+8      # ‖p(t_v) − x_v‖² at t_v
        hand_via_point: [0.44, 0.10, 0.33]
        hand_via_time: 0.2
        tool_cone_weight: 1.0e+6     # max(0, ∠(tool axis, down) − (34° − 3°))², every step
        tool_cone_direction: [0.0, 0.0, -1.0]
        tool_cone_angle: 0.6
        tool_cone_margin: 0.05
        obstacle_weight: 1.0e+8      # Σ max(0, margin − d)² over the checked points
        obstacle_shape: box
        obstacle_center: [0.47, 0.08, 0.20]
        obstacle_half_size: [0.04, 0.04, 0.08]
        obstacle_margin: 0.02
        obstacle_frames: "wrist_2_link"
        obstacle_link_points: 3
    lambda_init: 100.0
