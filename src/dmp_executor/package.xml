<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dmp_executor</name>
  <version>0.1.0</version>
  <description>Dynamic Movement Primitive integration and the cost functions of the PI2 paper, with a ROS 2 node that executes DMP rollouts on request.</description>
  <maintainer email="pi2-maintainers@example.com">PI2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>pi2_msgs_py</exec_depend>
  <exec_depend>robot_model</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>std_srvs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
