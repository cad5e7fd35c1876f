# The workspace on a stock ROS 2 Jazzy image: colcon build, then run a node.
# Not built in this project's CI (no Docker engine there); kept small and in step with the README.
#   docker build -f docker/Dockerfile -t sail .
#   docker run --rm -it sail                       # sim_node in realtime mode
#   docker compose -f docker/compose.yaml up       # the whole graph, one ros2 run per node
FROM ros:jazzy-ros-base

RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      python3-numpy python3-scipy python3-yaml python3-matplotlib python3-tqdm python3-numba python3-shapely \
      python3-pymap3d python3-nmea2 python3-serial \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /ws
COPY src/ src/
RUN . /opt/ros/jazzy/setup.sh && colcon build --base-paths src

# Discovery stays inside the container's host unless the user widens it on purpose.
ENV ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
COPY docker/entrypoint.sh /entrypoint.sh
ENTRYPOINT ["/entrypoint.sh"]
CMD ["ros2", "run", "sail_sim", "sim_node"]
