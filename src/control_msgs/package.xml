<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>control_msgs</name>
  <version>5.8.0</version>
  <description>
    The part of ros2_control's control_msgs interface that a joint_trajectory_controller's action
    needs (FollowJointTrajectory, JointTolerance, JointComponentTolerance), written from the
    interface's standard field definitions so that its type hashes equal the real package's:
    clients and servers built from either talk to each other. No wheel of control_msgs exists,
    so the set-up step builds this one.
  </description>
  <maintainer email="pi2-maintainers@example.com">PI2 maintainers</maintainer>
  <!-- The interface (names, fields, constants) is control_msgs', by the ros2_control Development
       Team, under BSD-3-Clause (see LICENSE); these files restate it with comments of their own. -->
  <license>BSD-3-Clause</license>
  <author>ros2_control Development Team (the control_msgs interface)</author>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>action_msgs</depend>
  <depend>builtin_interfaces</depend>
  <depend>std_msgs</depend>
  <depend>trajectory_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>
  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
