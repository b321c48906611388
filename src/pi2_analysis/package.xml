<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pi2_analysis</name>
  <version>0.1.0</version>
  <description>The analysis of recorded learning runs (no ROS): a recording read into a run (resumed runs merged), summary and per-update tables, cost, exploration and trajectory plots.</description>
  <maintainer email="pi2-maintainers@example.com">PI2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>dmp_executor</exec_depend>
  <exec_depend>pi2_learner</exec_depend>
  <exec_depend>pi2_msgs_py</exec_depend>
  <exec_depend>pi2_recording</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
