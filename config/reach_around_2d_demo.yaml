# Task fitted by scripts/fit_demo.py to csv:config/demos/reach_demo.csv (discrete DMP, D = 10, method forcing).
# Fit error relative to each joint's amplitude: RMS 0.00493, 0.00303; max 0.0128, 0.00988.
/**:
  ros__parameters:
    task:
      n_kernels: 10
      n_steps: 100
      duration: 1.0
      substeps: 10
      name: reach_around_2d_demo
      kind: discrete
      cost: terms
      joint_names:
      - shoulder
      - elbow
      start:
      - 0.0
      - 0.0
      goal:
      - 1.0
      - 1.0
      position_min:
      - -0.2
      - -0.2
      position_max:
      - 1.1
      - 1.1
      velocity_max:
      - 4.0
      - 4.0
      demo_source: csv:config/demos/reach_demo.csv
      demo_rms_error:
      - 0.004931078077131612
      - 0.00302806329945871
      demo_max_error:
      - 0.012849671605257962
      - 0.009877754837460135
      cost_params:
        acceleration_weight: 1000.0
        control_weight: 0.0
        position_limit_weight: 100000000.0
        position_margin: 0.05
        velocity_limit_weight: 100000000.0
        velocity_margin: 0.2
        acceleration_limit_weight: 0.0
        acceleration_margin: 0.0
        region_weight: 100000000.0
        region_center:
        - 0.55
        - 0.45
        region_radius:
        - 0.25
        - 0.25
        region_margin: 0.1
        via_weight: 0.0
        via_time: 0.0
        goal_weight: 100000000.0
    lambda_init: 100.0
    theta_init:
    - -167.6071326409369
    - -445.94242943070753
    - -1253.6663328427342
    - -2641.706541444417
    - -4296.164156001173
    - -4329.429667738614
    - 1073.7195333099748
    - 11419.718450473529
    - 11902.812423909229
    - -20186.784677348183
    - -169.19051716279415
    - -396.5285059522017
    - -849.8249741445142
    - -1343.0593892004676
    - -1415.0701850248588
    - 37.35258143139653
    - 3305.245914717752
    - 2670.8788086467666
    - -7610.968505010025
    - 5244.97776147513
