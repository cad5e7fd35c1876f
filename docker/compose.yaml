# The node graph with one `ros2 run` per node, as the README describes (lockstep, scripted teacher).
# All services share the host's network namespace and one ROS domain; discovery stays on localhost.
x-node: &node
  image: sail
  build:
    context: ..
    dockerfile: docker/Dockerfile
  network_mode: host
  ipc: host
  environment:
    ROS_DOMAIN_ID: "42"
    ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST

services:
  sim:
    <<: *node
    command: ros2 run sail_sim sim_node --ros-args -p mode:=lockstep
  perception_teacher:
    <<: *node
    command: ros2 run sail_perception perception_node --ros-args -r __ns:=/teacher -p mode:=lockstep
  perception_robot1:
    <<: *node
    command: ros2 run sail_perception perception_node --ros-args -r __ns:=/robot1 -p mode:=lockstep
  perception_robot2:
    <<: *node
    command: ros2 run sail_perception perception_node --ros-args -r __ns:=/robot2 -p mode:=lockstep
  agent:
    <<: *node
    command: ros2 run sail_agent agent_node --ros-args -p mode:=lockstep -p checkpoint_path:=/ws/runs/agent.ckpt
    volumes:
      - ../runs:/ws/runs
  teacher:
    <<: *node
    command: ros2 run sail_teleop autopilot_node --ros-args -p mode:=lockstep
