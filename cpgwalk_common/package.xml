<?xml version="1.0"?>
<package format="3">
  <name>cpgwalk_common</name>
  <version>0.1.0</version>
  <description>
    Plumbing shared by cpg_controller and walker_sim: the parameter schema every node
    declares its parameters from, exit codes, params-file reading, stamp arithmetic, the
    fast CDR path of the loop's messages, realtime settings, and the ROS-side helpers
    (QoS profiles, parameter declaration, the node main, lifecycle, event reports).
  </description>
  <maintainer email="maintainers@cpgwalker.invalid">CPG walker maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
