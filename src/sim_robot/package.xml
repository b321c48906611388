<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sim_robot</name>
  <version>0.1.0</version>
  <description>A MuJoCo-simulated arm (the package's planar arms, or any MJCF/URDF arm model) that speaks the interfaces of a ros2_control robot (joint_trajectory_controller's joint_trajectory topic, joint_states, /clock), for learning on a robot without one.</description>
  <maintainer email="pi2-maintainers@example.com">PI2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>pi2_msgs_py</exec_depend>
  <exec_depend>robot_model</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-mujoco-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
