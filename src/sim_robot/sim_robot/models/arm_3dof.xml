<!-- A 3-DOF planar arm (SCARA-like: every hinge turns about z, gravity along -z loads no joint).
     Joint names are the 3-D tasks' (config/discrete_3d.yaml, rhythmic_3d.yaml).  Links are capsules
     with explicit masses and inertias; each joint has viscous damping, Coulomb friction and a motor
     (rotor) inertia.  One actuator per joint is the joint_trajectory_controller's effort loop:
     force = ctrl - kp*q - kd*qdot, clamped to forcerange (the torque limit), where the simulator
     sets ctrl = tau_ff + kp*q_ref + kd*qdot_ref; kp = -biasprm[1], kd = -biasprm[2]. -->
<mujoco model="arm_3dof">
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
        <body name="link_3" pos="0.25 0 0">
          <joint name="joint_z" damping="0.1" frictionloss="0.02"/>
          <geom fromto="0 0 0 0.20 0 0"/>
          <inertial pos="0.10 0 0" mass="0.4" diaginertia="0.0002 0.0014 0.0014"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <general name="joint_x" joint="joint_x" biasprm="0 -900 -40" forcerange="-60 60"/>
    <general name="joint_y" joint="joint_y" biasprm="0 -500 -15" forcerange="-40 40"/>
    <general name="joint_z" joint="joint_z" biasprm="0 -150 -3" forcerange="-12 12"/>
  </actuator>
</mujoco>
