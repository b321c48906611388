<!-- A 6-joint industrial arm of the UR5's shape (this workspace's own model, written from the published
     kinematic dimensions: base height 0.089 m, upper arm 0.425 m, forearm 0.392 m, wrist offsets
     0.109 / 0.095 / 0.082 m; shoulder and elbow offsets 0.136 / 0.120 m), standing in gravity, for
     reaching a tool pose (config/reach_pose_6d.yaml).  Joints shoulder_pan, shoulder_lift, elbow,
     wrist_1, wrist_2, wrist_3; the tool is the site "tool" on the flange, its z axis the tool's
     approach axis (pointing out of the flange), 0.10 m beyond it.  Links are capsules with explicit
     masses and inertias (roughly the UR5's); each joint has a range (the task's limits), viscous
     damping, Coulomb friction and rotor inertia.  One actuator per joint is the
     joint_trajectory_controller's effort loop: force = ctrl - kp*q - kd*qdot, clamped to forcerange,
     kp = -biasprm[1], kd = -biasprm[2].  A box "obstacle" (no contacts) marks the example's
     forbidden region. -->
<mujoco model="arm_ur6">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 -9.81"/>
  <default>
    <joint type="hinge" damping="1.0" frictionloss="0.1" armature="0.05" limited="true"/>
    <geom type="capsule" size="0.05" contype="0" conaffinity="0"/>
    <general gaintype="fixed" gainprm="1" biastype="affine" forcelimited="true" ctrllimited="false"/>
  </default>
  <worldbody>
    <geom name="base" type="cylinder" size="0.075 0.04" pos="0 0 0.04"/>
    <body name="shoulder_link" pos="0 0 0.089">
      <joint name="shoulder_pan" axis="0 0 1" range="-3.1 3.1"/>
      <geom fromto="0 0 -0.04 0 0 0.04" size="0.06"/>
      <inertial pos="0 0 0" mass="3.7" diaginertia="0.0103 0.0103 0.0067"/>
      <body name="upper_arm_link" pos="0 0.136 0" quat="0.7071067811865476 0 0.7071067811865476 0">
        <joint name="shoulder_lift" axis="0 1 0" range="-3.1 3.1"/>
        <geom fromto="0 0 0 0 0 0.425" size="0.055"/>
        <inertial pos="0 0 0.2125" mass="8.393" diaginertia="0.134 0.134 0.0151"/>
        <body name="forearm_link" pos="0 -0.120 0.425">
          <joint name="elbow" axis="0 1 0" range="-3.0 3.0"/>
          <geom fromto="0 0 0 0 0 0.392" size="0.045"/>
          <inertial pos="0 0 0.196" mass="2.275" diaginertia="0.0312 0.0312 0.0041"/>
          <body name="wrist_1_link" pos="0 0 0.392" quat="0.7071067811865476 0 0.7071067811865476 0">
            <joint name="wrist_1" axis="0 1 0" range="-3.1 3.1"/>
            <geom fromto="0 0 0 0 0.109 0" size="0.04"/>
            <inertial pos="0 0.05 0" mass="1.219" diaginertia="0.0026 0.0026 0.0022"/>
            <body name="wrist_2_link" pos="0 0.109 0">
              <joint name="wrist_2" axis="0 0 1" range="-3.1 3.1"/>
              <geom fromto="0 0 0 0 0 0.095" size="0.04"/>
              <inertial pos="0 0 0.05" mass="1.219" diaginertia="0.0026 0.0026 0.0022"/>
              <body name="wrist_3_link" pos="0 0 0.095">
                <joint name="wrist_3" axis="0 1 0" range="-3.1 3.1"/>
                <geom fromto="0 0 0 0 0.082 0" size="0.035"/>
                <inertial pos="0 0.07 0" mass="0.188" diaginertia="0.0001 0.0001 0.0001"/>
                <body name="flange" pos="0 0.082 0" quat="0.7071067811865476 -0.7071067811865476 0 0">
                  <site name="tool" pos="0 0 0.10" size="0.015"/>
                  <geom fromto="0 0 0 0 0 0.10" size="0.015"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <geom name="obstacle" type="box" size="0.04 0.04 0.08" pos="0.47 0.08 0.20" rgba="1 0.3 0.3 0.4"/>
  </worldbody>
  <actuator>
    <general name="shoulder_pan" joint="shoulder_pan" biasprm="0 -4000 -150" forcerange="-150 150"/>
    <general name="shoulder_lift" joint="shoulder_lift" biasprm="0 -6000 -200" forcerange="-150 150"/>
    <general name="elbow" joint="elbow" biasprm="0 -4000 -120" forcerange="-150 150"/>
    <general name="wrist_1" joint="wrist_1" biasprm="0 -600 -15" forcerange="-28 28"/>
    <general name="wrist_2" joint="wrist_2" biasprm="0 -600 -15" forcerange="-28 28"/>
    <general name="wrist_3" joint="wrist_3" biasprm="0 -300 -8" forcerange="-28 28"/>
  </actuator>
</mujoco>
