<!-- A human teacher: realtime, teleop_node turns the teacher boat from key names on /keyboard/key
     (ros2 run sail_teleop keyboard_node in a terminal, or the browser console); keys 1 and 2 select a
     robot to take over and steer (its <robot>/takeover records), 0 the teacher's own boat again.
     ros2 launch sail_bringup teacher.launch.xml
     ros2 launch sail_bringup teacher.launch.xml learner:=bc
     With person_model:=true a model of a person (person_node) types the scripted teacher's decisions on
     /keyboard/key instead: for tests and measurements. -->
<launch>
  <arg name="teacher_boat" default="teacher" description="the boat the human drives"/>
  <arg name="robot1" default="robot1" description="the first robot boat"/>
  <arg name="robot2" default="robot2" description="the second robot boat"/>
  <arg name="learner" default="bc_takeover"
       description="the learner: a sail_agent preset (paper, dqfd, margin, bc, bc_td, bc_takeover); its values are the agent's defaults"/>
  <arg name="reaction_steps" default="10"
       description="a person's reaction time in frames (0.25 s at 40 frames/s): a demonstration's state is labelled with the action applied this many frames later"/>
  <arg name="person_model" default="false"
       description="true: person_node types the keys (a model of a person at the keyboard), for tests and measurements"/>
  <arg name="person_seed" default="0" description="seed of the person model's reaction times and slips"/>
  <arg name="console_port" default="0"
       description="the port of the teacher's web console (0 = any free port; its URL is on /sail_web_console/url)"/>
  <include file="$(find-pkg-share sail_bringup)/launch/graph.launch.xml">
    <arg name="mode" value="realtime"/>
    <arg name="hold_until_command" value="[$(var teacher_boat)]"/>
  </include>
  <node pkg="sail_teleop" exec="web_console_node" name="sail_web_console">
    <param name="teacher_boat" value="$(var teacher_boat)"/>
    <param name="port" value="$(var console_port)"/>
  </node>
  <node pkg="sail_teleop" exec="person_node" name="sail_person" if="$(var person_model)">
    <param name="boat" value="$(var teacher_boat)"/>
    <param name="seed" value="$(var person_seed)"/>
    <param name="takeover_boats" value="[$(var robot1), $(var robot2)]"/>
  </node>
  <node pkg="sail_teleop" exec="teleop_node" name="sail_teleop">
    <param name="cmd_vel_topic" value="/$(var teacher_boat)/cmd_vel"/>
    <param name="takeover_boats" value="[$(var robot1), $(var robot2)]"/>
  </node>
</launch>
