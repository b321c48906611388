<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>robot_model</name>
  <version>0.1.0</version>
  <description>One robot description from an MJCF or URDF file (or the robot_description topic's text): the task's joints, their limits, named frames, the MuJoCo model for the simulator, and the kinematics for task-space costs. Plain Python and MuJoCo, no ROS import.</description>
  <maintainer email="pi2-maintainers@example.com">PI2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-mujoco-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
