#!/usr/bin/env bash
# Install the real ROS 2 Jazzy command line (ros2cli, launch, launch_ros, launch_testing) from the
# local kit ../shared/ros2cli (upstream release tags as wheels, see its README.md) next to the
# project's environment, into a build folder; the venv itself is not changed.
#
#   ros2cli.sh            # install (or check) into ${FFSM_ROS2CLI_PREFIX:-ffsm_ws/build/ros2cli}
#   ros2cli.sh --if-kit   # the same, but only report and return 0 when the kit is absent
#
#   FFSM_ROS2CLI_KIT=DIR  the kit folder (install.sh + wheels/); default <repo>/../shared/ros2cli
#
# Idempotent: a stamp (hash of the kit's installer and wheels + the venv stamp) makes a second
# run return without reinstalling.  env.sh sources PREFIX/env.sh when it exists, so afterwards
# `source ffsm_ws/tools/env.sh` gives `ros2`, `ros2 launch` and the launch_testing pytest plugin.
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
KIT="${FFSM_ROS2CLI_KIT:-${REPO_ROOT}/../shared/ros2cli}"
PREFIX="${FFSM_ROS2CLI_PREFIX:-${REPO_ROOT}/ffsm_ws/build/ros2cli}"
log() { echo "[ros2cli] $*" >&2; }

if [[ ! -f "${KIT}/install.sh" ]]; then
  if [[ "${1:-}" == "--if-kit" ]]; then
    log "no kit at ${KIT}: the ros2 CLI is not installed"
    exit 0
  fi
  log "no kit at ${KIT} (set FFSM_ROS2CLI_KIT to a folder with install.sh and wheels/)"
  exit 1
fi
KIT="$(cd "${KIT}" && pwd)"

# shellcheck source=env.sh
source "${REPO_ROOT}/ffsm_ws/tools/env.sh"
want="$( { cd "${KIT}" && find install.sh wheels src -type f -print0 | LC_ALL=C sort -z \
           | xargs -0 sha256sum; cat "${REPO_ROOT}/.stamps/bootstrap.sha256" 2>/dev/null || true;
           python3 -c 'import sys; print(sys.version)'; } | sha256sum | cut -d' ' -f1)"
stamp="${PREFIX}/.ffsm_stamp"
if [[ -f "${stamp}" && -f "${PREFIX}/env.sh" && "$(cat "${stamp}")" == "${want}" ]]; then
  log "up to date (${PREFIX})"
  exit 0
fi
log "installing from ${KIT} into ${PREFIX}"
rm -f "${stamp}"
bash "${KIT}/install.sh" "${PREFIX}"
echo "${want}" > "${stamp}"
log "done; 'source ffsm_ws/tools/env.sh' now gives ros2"
