<!-- A real boat's graph: no sim. world_node publishes the world of the charted course, nmea_node reads the
     instruments, odom_node and wind_node make the boat's odom and apparent_wind, chart_ranger_node and
     referee_node its scans and rewards, perception_node its state, agent_node its cmd_vel (greedy from a
     checkpoint with evaluate:=true resume:=true), and rudder_node turns cmd_vel into the rudder's angle.
     ros2 launch sail_bringup boat.launch.xml course_file:=<course.geojson> serial_port:=/dev/ttyUSB0 \
         checkpoint:=<checkpoint.npz>
     A recorded log instead of the instruments, on the log's own clock: source:=file file:=<log.nmea> log_clock:=true -->
<launch>
  <arg name="boat" default="robot1" description="the boat's name (its namespace); the agent sails it"/>
  <arg name="course_file" default="$(find-pkg-share sail_sim)/config/course_lake_geo.geojson"
       description="the charted course, YAML with a datum or GeoJSON: the map's origin and the world's course"/>
  <arg name="source" default="serial" description="nmea_node's source: serial, udp or file"/>
  <arg name="serial_port" default="/dev/ttyUSB0" description="the instruments' serial port"/>
  <arg name="baud_rate" default="4800" description="its speed"/>
  <arg name="file" default="''" description="a recorded NMEA log (source:=file)"/>
  <arg name="replay" default="recorded_pace" description="recorded_pace or fast (source:=file)"/>
  <arg name="replay_rate" default="1.0" description="recorded_pace's speed: 2 is twice as fast (source:=file)"/>
  <arg name="log_clock" default="false" description="stamp the log's readings with its own time, on /clock (source:=file)"/>
  <arg name="mount_offset_deg" default="0.0" description="the wind instrument's zero mark, CCW from the bow"/>
  <arg name="learner" default="paper"
       description="the learner: a sail_agent preset (paper, dqfd, margin, bc, bc_td, bc_takeover); the checkpoint's"/>
  <arg name="checkpoint" default="''" description="agent checkpoint file, trained for this boat ('' = none)"/>
  <arg name="resume" default="true" description="load the checkpoint at start"/>
  <arg name="evaluate" default="true" description="greedy, no learning (needs the checkpoint)"/>
  <arg name="contact_resets_to_start" default="false" description="the world's contact rule (the referee's)"/>

  <node pkg="sail_sim" exec="world_node" name="sail_world">
    <param name="boats" value="[$(var boat)]"/>
    <param name="course_file" value="$(var course_file)"/>
    <param name="contact_resets_to_start" value="$(var contact_resets_to_start)"/>
  </node>
  <node pkg="sail_boat" exec="nmea_node" name="sail_nmea" namespace="/$(var boat)">
    <param from="$(find-pkg-share sail_boat)/config/boat.yaml"/>
    <param name="source" value="$(var source)"/>
    <param name="serial_port" value="$(var serial_port)"/>
    <param name="baud_rate" value="$(var baud_rate)"/>
    <param name="file" value="$(var file)"/>
    <param name="replay" value="$(var replay)"/>
    <param name="replay_rate" value="$(var replay_rate)"/>
    <param name="log_clock" value="$(var log_clock)"/>
  </node>
  <node pkg="sail_boat" exec="odom_node" name="sail_boat_odom" namespace="/$(var boat)">
    <param from="$(find-pkg-share sail_boat)/config/boat.yaml"/>
    <param name="course_file" value="$(var course_file)"/>
  </node>
  <node pkg="sail_boat" exec="wind_node" name="sail_boat_wind" namespace="/$(var boat)">
    <param from="$(find-pkg-share sail_boat)/config/boat.yaml"/>
    <param name="mount_offset_deg" value="$(var mount_offset_deg)"/>
  </node>
  <node pkg="sail_perception" exec="chart_ranger_node" name="sail_chart_ranger" namespace="/$(var boat)"/>
  <node pkg="sail_sim" exec="referee_node" name="sail_referee"/>
  <node pkg="sail_perception" exec="perception_node" name="sail_perception" namespace="/$(var boat)"/>
  <node pkg="sail_agent" exec="agent_node" name="sail_agent">
    <param from="$(find-pkg-share sail_agent)/config/agent.yaml"/>
    <param name="boats" value="[$(var boat)]"/>
    <param name="teacher_boats" value="[]"/>
    <param name="learner" value="$(var learner)"/>
    <param name="checkpoint_path" value="$(var checkpoint)"/>
    <param name="resume" value="$(var resume)"/>
    <param name="evaluate" value="$(var evaluate)"/>
    <param name="anchoring" value="false"/>
  </node>
  <node pkg="sail_boat" exec="rudder_node" name="sail_rudder" namespace="/$(var boat)">
    <param from="$(find-pkg-share sail_boat)/config/boat.yaml"/>
  </node>
</launch>
