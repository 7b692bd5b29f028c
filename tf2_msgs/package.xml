<?xml version="1.0"?>
<package format="3">
  <name>tf2_msgs</name>
  <version>0.36.0</version>
  <description>
    The message type of /tf and /tf_static (TFMessage), for machines whose ROS 2 comes
    from the PyPI wheels, which do not include tf2_msgs. scripts/setup builds it only
    when no system ROS provides tf2_msgs; the definition is the standard one, so the
    type name and its hash are those every ROS 2 tool expects.
  </description>
  <maintainer email="maintainers@cpgwalker.invalid">CPG walker maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>geometry_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
