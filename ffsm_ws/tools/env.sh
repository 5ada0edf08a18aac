# shellcheck shell=bash
# Source me:  source ffsm_ws/tools/env.sh
# Activates the project venv (ROS 2 Jazzy wheels) or, with FFSM_USE_SYSTEM_ROS=1,
# keeps the already sourced ROS install; then overlays ffsm_ws/install if built.
# Works from bash (also under `set -euo pipefail`).

_ffsm_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
_ffsm_venv="${FFSM_VENV:-${_ffsm_root}/.venv}"

# Prepend $2 to the colon-separated variable named $1 unless already present.
_ffsm_prepend() {
  local cur="${!1:-}"
  case ":${cur}:" in
    *":$2:"*) ;;
    *) export "$1=$2${cur:+:${cur}}" ;;
  esac
}

if [[ "${FFSM_USE_SYSTEM_ROS:-0}" != "1" ]]; then
  if [[ ! -x "${_ffsm_venv}/bin/python" ]]; then
    echo "ffsm env.sh: no venv at ${_ffsm_venv}; run 'make setup' first" >&2
    return 1 2>/dev/null || exit 1
  fi
  export VIRTUAL_ENV="${_ffsm_venv}"
  _ffsm_prepend PATH "${_ffsm_venv}/bin"
  # The venv prefix is the ROS "underlay": share/ (ament index, CMake configs)
  # and lib/ (shared libraries of the ROS wheels).
  _ffsm_prepend AMENT_PREFIX_PATH "${_ffsm_venv}"
  _ffsm_prepend CMAKE_PREFIX_PATH "${_ffsm_venv}"
  _ffsm_prepend LD_LIBRARY_PATH "${_ffsm_venv}/lib"
  export ROS_DISTRO="${ROS_DISTRO:-jazzy}"
  export ROS_VERSION=2
  export ROS_PYTHON_VERSION=3
fi

# Tests and demos only talk on loopback unless the caller says otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"

if [[ -f "${_ffsm_root}/ffsm_ws/install/local_setup.bash" ]]; then
  # colcon's scripts read unset variables; relax nounset while sourcing them.
  case $- in *u*) _ffsm_u=1; set +u ;; *) _ffsm_u=0 ;; esac
  COLCON_CURRENT_PREFIX="${_ffsm_root}/ffsm_ws/install"
  # shellcheck disable=SC1091
  source "${_ffsm_root}/ffsm_ws/install/local_setup.bash"
  unset COLCON_CURRENT_PREFIX
  [[ "${_ffsm_u}" == 1 ]] && set -u
  unset _ffsm_u
fi
# The real ROS 2 command line (ros2, ros2 launch, launch_testing), when installed by
# `make cli` / `make test` from ../shared/ros2cli (tools/ros2cli.sh); a sourced ROS install has
# its own.
_ffsm_cli="${FFSM_ROS2CLI_PREFIX:-${_ffsm_root}/ffsm_ws/build/ros2cli}"
if [[ "${FFSM_USE_SYSTEM_ROS:-0}" != "1" && -f "${_ffsm_cli}/env.sh" ]]; then
  # shellcheck disable=SC1091
  source "${_ffsm_cli}/env.sh"
fi
unset _ffsm_root _ffsm_venv _ffsm_cli
unset -f _ffsm_prepend
