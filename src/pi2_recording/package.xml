<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pi2_recording</name>
  <version>0.1.0</version>
  <description>Run recordings of the PI2 DMP learning nodes: a rosbag2-compatible MCAP writer, reader and recovery, the recording format, and the recorder node.</description>
  <maintainer email="pi2-maintainers@example.com">PI2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>pi2_msgs_py</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
