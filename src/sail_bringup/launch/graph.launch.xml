<!-- The sailing graph without its teacher: the sim, one perception node per boat (or one for all of them:
     shared_perception:=true), the agent; with
     sim_sensors:=false also the referee and a chart ranger per boat, in place of the sim's scans and rewards.
     Included by lockstep.launch.xml (the scripted teacher), split.launch.xml and teacher.launch.xml (a
     human at the keyboard); the world (course, contact rule) is configured on the sim alone. -->
<launch>
  <arg name="mode" default="lockstep" description="lockstep (reliable, the sim waits for every answer) or realtime"/>
  <arg name="teacher_boat" default="teacher" description="the boat the teacher drives"/>
  <arg name="robot1" default="robot1" description="the first robot boat"/>
  <arg name="robot2" default="robot2" description="the second robot boat"/>
  <arg name="learner" default="paper"
       description="the learner: a sail_agent preset (paper, dqfd, margin, bc, bc_td, bc_takeover); its values are the agent's defaults"/>
  <arg name="reaction_steps" default="0"
       description="the teacher's reaction time in frames, for a network learner's demonstrations (0: the scripted teacher)"/>
  <arg name="m" default="100" description="Voronoi generators (the paper learner's discrete states)"/>
  <arg name="seed" default="0" description="seed of the world and the agent"/>
  <arg name="discretiser" default="random" description="random (the paper's) or kmeans"/>
  <arg name="teach_rounds" default="10" description="teacher rounds per teaching phase"/>
  <arg name="anchor_steps" default="500000" description="frames per anchor phase"/>
  <arg name="total_steps" default="3000000" description="frames until the schedule is done"/>
  <arg name="measure_every_steps" default="10000" description="window of the summed-reward measurement"/>
  <arg name="checkpoint" default="''" description="agent checkpoint file ('' = none)"/>
  <arg name="checkpoint_interval_steps" default="100000" description="frames between periodic checkpoints"/>
  <arg name="resume" default="false" description="load the checkpoint at start if it exists"/>
  <arg name="evaluate" default="false" description="greedy robots, no learning (with resume)"/>
  <arg name="course_file" default="''" description="course YAML ('' = the sim's default course)"/>
  <arg name="lockstep_timeout" default="2.0" description="seconds lockstep waits for an answer"/>
  <arg name="contact_resets_to_start" default="false" description="a boat touching the boundary restarts"/>
  <arg name="hold_until_command" default="[]"
       description="boats whose first command the world waits for at frame 0 (a human teacher's: it does not move before the first key)"/>
  <arg name="restart_every_rounds" default="0"
       description="every boat restarts at a varied start after this many rounds (0 = never; the headless trainer gives bc_takeover 2)"/>
  <arg name="boats" default="[$(var teacher_boat), $(var robot1), $(var robot2)]" description="every boat"/>
  <arg name="shared_perception" default="false"
       description="false: a perception_node per boat, each its own process; true: one perception_node serving every boat"/>
  <arg name="sim_sensors" default="true"
       description="true: the sim publishes scans, rewards, events; false: its physics only, and a chart_ranger_node per boat and referee_node make them (a real boat's path)"/>

  <node pkg="sail_sim" exec="sim_node" name="sail_sim">
    <param from="$(find-pkg-share sail_sim)/config/sim.yaml"/>
    <param name="boats" value="$(var boats)"/>
    <param name="mode" value="$(var mode)"/>
    <param name="course_file" value="$(var course_file)"/>
    <param name="seed" value="$(var seed)"/>
    <param name="lockstep_timeout" value="$(var lockstep_timeout)"/>
    <param name="contact_resets_to_start" value="$(var contact_resets_to_start)"/>
    <param name="restart_every_rounds" value="$(var restart_every_rounds)"/>
    <param name="hold_until_command" value="$(var hold_until_command)"/>
    <param name="publish_scans" value="$(var sim_sensors)"/>
    <param name="publish_referee" value="$(var sim_sensors)"/>
  </node>
  <node pkg="sail_sim" exec="referee_node" name="sail_referee" unless="$(var sim_sensors)">
    <param name="mode" value="$(var mode)"/>
  </node>
  <node pkg="sail_perception" exec="chart_ranger_node" name="sail_chart_ranger" namespace="/$(var teacher_boat)"
        unless="$(var sim_sensors)">
    <param name="mode" value="$(var mode)"/>
  </node>
  <node pkg="sail_perception" exec="chart_ranger_node" name="sail_chart_ranger" namespace="/$(var robot1)"
        unless="$(var sim_sensors)">
    <param name="mode" value="$(var mode)"/>
  </node>
  <node pkg="sail_perception" exec="chart_ranger_node" name="sail_chart_ranger" namespace="/$(var robot2)"
        unless="$(var sim_sensors)">
    <param name="mode" value="$(var mode)"/>
  </node>
  <node pkg="sail_perception" exec="perception_node" name="sail_perception" namespace="/$(var teacher_boat)"
        unless="$(var shared_perception)">
    <param name="mode" value="$(var mode)"/>
  </node>
  <node pkg="sail_perception" exec="perception_node" name="sail_perception" namespace="/$(var robot1)"
        unless="$(var shared_perception)">
    <param name="mode" value="$(var mode)"/>
  </node>
  <node pkg="sail_perception" exec="perception_node" name="sail_perception" namespace="/$(var robot2)"
        unless="$(var shared_perception)">
    <param name="mode" value="$(var mode)"/>
  </node>
  <node pkg="sail_perception" exec="perception_node" name="sail_perception" if="$(var shared_perception)">
    <param name="mode" value="$(var mode)"/>
    <param name="boats" value="$(var boats)"/>
  </node>
  <node pkg="sail_agent" exec="agent_node" name="sail_agent">
    <param from="$(find-pkg-share sail_agent)/config/agent.yaml"/>
    <param name="boats" value="$(var boats)"/>
    <param name="teacher_boats" value="[$(var teacher_boat)]"/>
    <param name="mode" value="$(var mode)"/>
    <param name="learner" value="$(var learner)"/>
    <param name="reaction_steps" value="$(var reaction_steps)"/>
    <param name="m" value="$(var m)"/>
    <param name="seed" value="$(var seed)"/>
    <param name="discretiser" value="$(var discretiser)"/>
    <param name="teach_rounds" value="$(var teach_rounds)"/>
    <param name="anchor_steps" value="$(var anchor_steps)"/>
    <param name="total_steps" value="$(var total_steps)"/>
    <param name="measure_every_steps" value="$(var measure_every_steps)"/>
    <param name="checkpoint_path" value="$(var checkpoint)"/>
    <param name="checkpoint_interval_steps" value="$(var checkpoint_interval_steps)"/>
    <param name="resume" value="$(var resume)"/>
    <param name="evaluate" value="$(var evaluate)"/>
  </node>
</launch>
