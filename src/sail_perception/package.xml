<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sail_perception</name>
  <version>0.1.0</version>
  <description>Nearness Fourier state of the paper from range scans and apparent wind, and range scans from a boat's pose on the course chart: its ROS 2 nodes.</description>
  <maintainer email="sailing@example.org">Sailing RL team</maintainer>
  <license>Apache-2.0</license>

  <depend>rclpy</depend>
  <depend>sail_common</depend>
  <depend>sail_sim</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>nav_msgs</depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>

  <depend>builtin_interfaces</depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
