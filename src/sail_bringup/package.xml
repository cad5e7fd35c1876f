<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sail_bringup</name>
  <version>0.1.0</version>
  <description>The node graph runner, the headless experiment (sail-experiment) and its report (sail-report).</description>
  <maintainer email="sailing@example.org">Sailing RL team</maintainer>
  <license>Apache-2.0</license>

  <depend>rclpy</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>std_srvs</depend>
  <depend>sail_common</depend>
  <depend>sail_sim</depend>
  <depend>sail_perception</depend>
  <depend>sail_agent</depend>
  <depend>sail_teleop</depend>
  <depend>sail_boat</depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <!-- sail_bringup.envs also imports gymnasium and pettingzoo: they come from requirements.txt (pinned), not rosdep. -->
  <!-- The session bags (bag_recorder_node, sail-experiment teacher bags) use rosbags, from requirements.txt too. -->
  <!-- sail-experiment's Ray engine (exp_ray) uses ray, from requirements.txt too. -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
