<!-- A 2-DOF planar arm (both hinges about z, gravity along -z loads no joint), joint names of the
     2-D tasks (config/discrete_2d.yaml, rhythmic_2d.yaml).  As arm_3dof.xml: capsule links with
     explicit masses and inertias, joint damping, Coulomb friction, rotor inertia, and one actuator
     per joint with force = ctrl - kp*q - kd*qdot clamped to forcerange (the torque limit). -->
<mujoco model="arm_2dof">
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 -9.81"/>
  <default>
    <joint type="hinge" axis="0 0 1" damping="0.5" frictionloss="0.05" armature="0.01"/>
    <geom type="capsule" size="0.03" contype="0" conaffinity="0"/>
    <general gaintype="fixed" gainprm="1" biastype="affine" forcelimited="true" ctrllimited="false"/>
  </default>
  <worldbody>
    <body name="link_1">
      <joint name="joint_x"/>
      <geom fromto="0 0 0 0.30 0 0"/>
      <inertial pos="0.15 0 0" mass="1.2" diaginertia="0.001 0.0095 0.0095"/>
      <body name="link_2" pos="0.30 0 0">
        <joint name="joint_y" damping="0.3"/>
        <geom fromto="0 0 0 0.25 0 0"/>
        <inertial pos="0.125 0 0" mass="0.8" diaginertia="0.0006 0.0045 0.0045"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <general name="joint_x" joint="joint_x" biasprm="0 -700 -30" forcerange="-40 40"/>
    <general name="joint_y" joint="joint_y" biasprm="0 -500 -15" forcerange="-30 30"/>
  </actuator>
</mujoco>
