# ffsm analysis service on a ROS 2 install.
#   docker build -f docker/Dockerfile -t ffsm .
#   docker run --rm -it ffsm            # starts analysis_node + planner_node
ARG ROS_DISTRO=jazzy
FROM ros:${ROS_DISTRO}-ros-base

ARG ROS_DISTRO
ENV RMW_IMPLEMENTATION=rmw_fastrtps_cpp
SHELL ["/bin/bash", "-o", "pipefail", "-c"]
WORKDIR /ws

# Dependencies first (cached while only sources change). pinocchio resolves to
# ros-${ROS_DISTRO}-pinocchio (the compiled kernel ffsm_kernel builds against it, with apt's
# pybind11-dev, eigen and boost.python), xacro to ros-${ROS_DISTRO}-xacro (ffsm_mount); dask
# and threadpoolctl (one BLAS thread per PSO worker) have no rosdep key, so they come from apt
# directly; rosbags, cma, toppra and pyarrow are on PyPI only (pip, below).
COPY ffsm_ws/src/ffsm_msgs/package.xml src/ffsm_msgs/package.xml
COPY ffsm_ws/src/ffsm_analysis/package.xml src/ffsm_analysis/package.xml
COPY ffsm_ws/src/ffsm_kernel/package.xml src/ffsm_kernel/package.xml
RUN apt-get update \
 && rosdep update --rosdistro "${ROS_DISTRO}" \
 && rosdep install --from-paths src --ignore-src -y --rosdistro "${ROS_DISTRO}" \
 && apt-get install -y --no-install-recommends python3-dask python3-distributed python3-threadpoolctl \
    python3-pip \
 && rm -rf /var/lib/apt/lists/*
# PyPI-only dependencies (no rosdep key, no Ubuntu 24.04 package), pinned as in
# ffsm_ws/requirements.txt: rosbags (planner record_bag), cma (CMA-ES of optimize_trajectory),
# toppra (time_optimal.py), pyarrow (the atlas Parquet store). tqdm comes from its rosdep key.
RUN python3 -m pip install --no-cache-dir --break-system-packages rosbags==0.11.9 cma==4.6.0 \
    toppra==0.6.10 pyarrow==26.0.1

COPY ffsm_ws/src src
RUN source "/opt/ros/${ROS_DISTRO}/setup.bash" \
 && colcon build --base-paths src --event-handlers console_cohesion+ \
 && rm -rf build log

COPY docker/entrypoint.sh /entrypoint.sh
RUN chmod +x /entrypoint.sh
ENTRYPOINT ["/entrypoint.sh"]
CMD ["ros2", "launch", "ffsm_analysis", "ffsm.launch.py"]
