<!-- The paper's experiment on the graph: lockstep, the scripted tacking teacher (autopilot_node).
     ros2 launch sail_bringup lockstep.launch.xml m:=100 contact_resets_to_start:=true -->
<launch>
  <arg name="teacher_boat" default="teacher" description="the boat the autopilot drives"/>
  <include file="$(find-pkg-share sail_bringup)/launch/graph.launch.xml">
    <arg name="mode" value="lockstep"/>
  </include>
  <node pkg="sail_teleop" exec="autopilot_node" name="sail_autopilot">
    <param name="boat" value="$(var teacher_boat)"/>
    <param name="mode" value="lockstep"/>
  </node>
</launch>
