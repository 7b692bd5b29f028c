<?xml version="1.0"?>
<package format="3">
  <name>walker_sim</name>
  <version>0.1.0</version>
  <description>
    Simulated passive-dynamic walker (Verdaasdonk, Koopman, van der Helm 2009, Appendices A
    and B) as a ROS 2 node that owns sim time, a gait monitor node, and the offline closed
    loop and analyses (Poincare maps, fixed points, sweeps, figures).
  </description>
  <maintainer email="maintainers@cpgwalker.invalid">CPG walker maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>cpgwalk_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>cpg_msgs</exec_depend>
  <exec_depend>cpg_controller</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
