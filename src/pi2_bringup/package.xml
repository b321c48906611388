<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pi2_bringup</name>
  <version>0.1.0</version>
  <description>The node graph of a learning run: a typed run configuration turned into the nodes to start (executables, parameters, namespaces), the subscriber counts and the simulated arm.</description>
  <maintainer email="pi2-maintainers@example.com">PI2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>dmp_executor</exec_depend>
  <exec_depend>pi2_learner</exec_depend>
  <exec_depend>pi2_msgs_py</exec_depend>
  <exec_depend>pi2_recording</exec_depend>
  <exec_depend>sim_robot</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
