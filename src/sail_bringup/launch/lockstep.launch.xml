<!-- The paper's experiment on the graph: lockstep, the scripted tacking teacher (autopilot_node), which
     also watches the robots and offers to take one over in trouble (its <robot>/takeover records; a learner
     that takes over, bc_takeover, takes the offers while the teacher's boat is anchored).
     ros2 launch sail_bringup lockstep.launch.xml m:=100 contact_resets_to_start:=true
     ros2 launch sail_bringup lockstep.launch.xml learner:=bc_takeover restart_every_rounds:=2 -->
<launch>
  <arg name="teacher_boat" default="teacher" description="the boat the autopilot drives"/>
  <arg name="robot1" default="robot1" description="the first robot boat"/>
  <arg name="robot2" default="robot2" description="the second robot boat"/>
  <include file="$(find-pkg-share sail_bringup)/launch/graph.launch.xml">
    <arg name="mode" value="lockstep"/>
  </include>
  <node pkg="sail_teleop" exec="autopilot_node" name="sail_autopilot">
    <param name="boat" value="$(var teacher_boat)"/>
    <param name="mode" value="lockstep"/>
    <param name="takeover_boats" value="[$(var robot1), $(var robot2)]"/>
  </node>
</launch>
