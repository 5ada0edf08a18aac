#!/usr/bin/env bash
# Source the ROS underlay and the ffsm overlay, then run the command.
set -e
# shellcheck disable=SC1090,SC1091
source "/opt/ros/${ROS_DISTRO}/setup.bash"
# shellcheck disable=SC1091
source "/ws/install/setup.bash"
exec "$@"
