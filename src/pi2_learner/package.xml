<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pi2_learner</name>
  <version>0.1.0</version>
  <description>PI2, PIBB and CMA-ES learners for DMP parameters, with ROS 2 learner and coordinator nodes, and the launcher of a run.</description>
  <maintainer email="pi2-maintainers@example.com">PI2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>dmp_executor</exec_depend>
  <exec_depend>pi2_msgs_py</exec_depend>
  <exec_depend>pi2_recording</exec_depend>
  <exec_depend>sim_robot</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-cma-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
