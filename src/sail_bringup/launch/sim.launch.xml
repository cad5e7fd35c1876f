<!-- The sim alone, realtime by default: its topics for tools, a controller of your own, or a look
     at the world (ros2 launch sail_bringup sim.launch.xml course_file:=/path/to/course.yaml). -->
<launch>
  <arg name="mode" default="realtime" description="realtime or lockstep"/>
  <arg name="boats" default="[teacher, robot1, robot2]" description="every boat"/>
  <arg name="course_file" default="''" description="course YAML ('' = the default course)"/>
  <arg name="seed" default="0" description="seed of the world"/>
  <arg name="contact_resets_to_start" default="false" description="a boat touching the boundary restarts"/>
  <node pkg="sail_sim" exec="sim_node" name="sail_sim">
    <param from="$(find-pkg-share sail_sim)/config/sim.yaml"/>
    <param name="boats" value="$(var boats)"/>
    <param name="mode" value="$(var mode)"/>
    <param name="course_file" value="$(var course_file)"/>
    <param name="seed" value="$(var seed)"/>
    <param name="contact_resets_to_start" value="$(var contact_resets_to_start)"/>
  </node>
</launch>
