<!-- A 7-DOF arm standing up in gravity (a redundant, Panda-like chain: roll/pitch alternating, an
     elbow offset), for task-space costs (config/reach_around_7d.yaml).  Joint names joint_1 ...
     joint_7; the hand is the site "hand" 0.1 m beyond the wrist.  Links are capsules with explicit
     masses and inertias; each joint has a range (the task's limits), viscous damping, Coulomb
     friction and rotor inertia.  One actuator per joint is the joint_trajectory_controller's
     effort loop: force = ctrl - kp*q - kd*qdot, clamped to forcerange, kp = -biasprm[1],
     kd = -biasprm[2].  A sphere "obstacle" (no contacts) marks where the example's forbidden region
     lies.  arm_7dof.urdf is the same arm as a URDF. -->
<mujoco model="arm_7dof">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 -9.81"/>
  <default>
    <joint type="hinge" damping="0.5" frictionloss="0.05" armature="0.02" limited="true"/>
    <geom type="capsule" size="0.04" contype="0" conaffinity="0"/>
    <general gaintype="fixed" gainprm="1" biastype="affine" forcelimited="true" ctrllimited="false"/>
  </default>
  <worldbody>
    <geom name="base" type="cylinder" size="0.08 0.05" pos="0 0 0.05"/>
    <body name="link_1" pos="0 0 0.1">
      <joint name="joint_1" axis="0 0 1" range="-2.9 2.9"/>
      <geom fromto="0 0 0 0 0 0.23"/>
      <inertial pos="0 0 0.12" mass="3.0" diaginertia="0.02 0.02 0.005"/>
      <body name="link_2" pos="0 0 0.23">
        <joint name="joint_2" axis="0 1 0" range="-1.8 1.8"/>
        <geom fromto="0 0 0 0 0 0.3"/>
        <inertial pos="0 0 0.15" mass="2.5" diaginertia="0.025 0.025 0.004"/>
        <body name="link_3" pos="0 0 0.3">
          <joint name="joint_3" axis="0 0 1" range="-2.9 2.9"/>
          <geom fromto="0 0 0 0.06 0 0.05"/>
          <inertial pos="0.03 0 0.03" mass="1.5" diaginertia="0.004 0.004 0.002"/>
          <body name="link_4" pos="0.06 0 0.05">
            <joint name="joint_4" axis="0 -1 0" range="-0.1 3.0"/>
            <geom fromto="0 0 0 -0.06 0 0.3"/>
            <inertial pos="-0.03 0 0.15" mass="1.5" diaginertia="0.015 0.015 0.002"/>
            <body name="link_5" pos="-0.06 0 0.3">
              <joint name="joint_5" axis="0 0 1" range="-2.9 2.9"/>
              <geom fromto="0 0 0 0 0 0.05" size="0.035"/>
              <inertial pos="0 0 0.025" mass="0.8" diaginertia="0.002 0.002 0.001"/>
              <body name="link_6" pos="0 0 0.05">
                <joint name="joint_6" axis="0 1 0" range="-1.8 2.0"/>
                <geom fromto="0 0 0 0.08 0 0.02" size="0.03"/>
                <inertial pos="0.04 0 0.01" mass="0.6" diaginertia="0.001 0.001 0.0008"/>
                <body name="link_7" pos="0.08 0 0.02" quat="0.7071067811865476 0 0.7071067811865476 0">
                  <joint name="joint_7" axis="0 0 1" range="-2.9 2.9"/>
                  <geom fromto="0 0 0 0 0 0.1" size="0.025"/>
                  <inertial pos="0 0 0.05" mass="0.4" diaginertia="0.0006 0.0006 0.0002"/>
                  <site name="hand" pos="0 0 0.1" size="0.02"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <geom name="obstacle" type="sphere" size="0.06" pos="0.42 0.03 0.64" rgba="1 0.3 0.3 0.4"/>
  </worldbody>
  <actuator>
    <general name="joint_1" joint="joint_1" biasprm="0 -2000 -80" forcerange="-120 120"/>
    <general name="joint_2" joint="joint_2" biasprm="0 -3000 -100" forcerange="-150 150"/>
    <general name="joint_3" joint="joint_3" biasprm="0 -1200 -40" forcerange="-80 80"/>
    <general name="joint_4" joint="joint_4" biasprm="0 -2000 -60" forcerange="-100 100"/>
    <general name="joint_5" joint="joint_5" biasprm="0 -300 -8" forcerange="-20 20"/>
    <general name="joint_6" joint="joint_6" biasprm="0 -300 -8" forcerange="-20 20"/>
    <general name="joint_7" joint="joint_7" biasprm="0 -100 -3" forcerange="-10 10"/>
  </actuator>
</mujoco>
