<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>collab_uav_tools</name>
  <version>0.1.0</version>
  <description>The collab-uav application: missions, sweeps, reports, bag recording and replay, topic tools, teleop, emulate and fly, and the process-graph builder that starts the nodes of every other package.</description>
  <maintainer email="maintainers@collab-uav.invalid">collab_uav maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>collab_uav_common</exec_depend>
  <exec_depend>collab_uav_control</exec_depend>
  <exec_depend>collab_uav_estimation</exec_depend>
  <exec_depend>collab_uav_sim</exec_depend>
  <exec_depend>collab_uav_emulator</exec_depend>
  <exec_depend>ardrone_bridge</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
