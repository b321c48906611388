# Task fitted by scripts/fit_demo.py to csv:config/demos/reach_demo.csv (discrete DMP, D = 10, method forcing).
# Fit error relative to each joint's amplitude: RMS 0.00485, 0.00304; max 0.0128, 0.00987.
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
      - 0.004846840470580847
      - 0.0030393931000769
      demo_max_error:
      - 0.012849662208800794
      - 0.009867464484815732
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
    - -167.6067553063704
    - -445.9433905095158
    - -1254.7251585665879
    - -2641.0523520133156
    - -4295.853458598232
    - -4329.105546938905
    - 1069.926216200771
    - 11413.457904190243
    - 11803.691033706522
    - -20133.084801236255
    - -169.2023992963346
    - -396.47089421682506
    - -849.7625537244381
    - -1343.246015863357
    - -1414.9441966635745
    - 36.836749971636664
    - 3298.6258360836846
    - 2668.8078331104844
    - -7665.105241072863
    - 5355.046030285849
