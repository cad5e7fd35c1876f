<!-- The paper's experiment on the graph as a real boat runs it: lockstep, the scripted teacher, the sim
     publishing its physics only (odom, apparent wind, true wind), each boat's scans from a chart_ranger_node
     on its odom and the rewards and events from referee_node. Frame for frame the same run as
     lockstep.launch.xml with the same arguments.
     ros2 launch sail_bringup split.launch.xml m:=100 contact_resets_to_start:=true -->
<launch>
  <include file="$(find-pkg-share sail_bringup)/launch/lockstep.launch.xml">
    <arg name="sim_sensors" value="false"/>
  </include>
</launch>
