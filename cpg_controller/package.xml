<?xml version="1.0"?>
<package format="3">
  <name>cpg_controller</name>
  <version>0.1.0</version>
  <description>
    Matsuoka half-centre CPG with P/D/I afferent feedback and a feedback delay line
    (Verdaasdonk, Koopman, van der Helm 2009, Appendix C), and the per-leg ROS 2 node that
    turns delayed joint states into stamped hip effort commands.
  </description>
  <maintainer email="maintainers@cpgwalker.invalid">CPG walker maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>cpgwalk_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>cpg_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
