#!/usr/bin/env bash
# Create the project-local Python venv with ROS 2 Jazzy from PyPI wheels.
#
#   ffsm_ws/tools/bootstrap.sh            # venv at <repo>/.venv (default)
#   FFSM_USE_SYSTEM_ROS=1 bootstrap.sh    # use a sourced ROS 2 install + rosdep instead
#
# Idempotent: a stamp (hash of requirements.txt + python version) makes a second
# run with unchanged requirements return without calling pip at all.
set -euo pipefail

REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
WS="${REPO_ROOT}/ffsm_ws"
VENV="${FFSM_VENV:-${REPO_ROOT}/.venv}"
REQ="${WS}/requirements.txt"
STAMP_DIR="${REPO_ROOT}/.stamps"
PYTHON="${PYTHON:-python3}"

log() { echo "[bootstrap] $*" >&2; }

if [[ "${FFSM_USE_SYSTEM_ROS:-0}" == "1" ]]; then
  if [[ "${ROS_DISTRO:-}" != "jazzy" ]] || ! python3 -c 'import rclpy' 2>/dev/null; then
    log "FFSM_USE_SYSTEM_ROS=1 needs a sourced ROS 2 Jazzy (ROS_DISTRO=jazzy, rclpy importable)."
    exit 1
  fi
  log "using the sourced ROS ${ROS_DISTRO}; installing dependencies with rosdep"
  rosdep install --from-paths "${WS}/src" --ignore-src -y
  exit 0
fi

"${PYTHON}" - <<'PY' || { log "Python 3.11 or newer is required (PYTHON=${PYTHON})"; exit 1; }
import sys
sys.exit(0 if sys.version_info >= (3, 11) else 1)
PY

pyver="$("${PYTHON}" -c 'import sys; print(sys.version)')"
want="$( (cat "${REQ}"; echo "${pyver}") | sha256sum | cut -d' ' -f1)"
stamp="${STAMP_DIR}/bootstrap.sha256"
if [[ -x "${VENV}/bin/python" && -f "${stamp}" && "$(cat "${stamp}")" == "${want}" ]]; then
  log "venv up to date (${VENV})"
  exit 0
fi

if [[ ! -x "${VENV}/bin/python" ]]; then
  log "creating venv ${VENV}"
  "${PYTHON}" -m venv "${VENV}"
fi
log "installing ${REQ}"
"${VENV}/bin/python" -m pip install --disable-pip-version-check -q -r "${REQ}"

# The wheels' exported CMake files name the wheel builder's Python and numpy
# include folders (/opt/python/cp311-cp311/...); point them at this venv's.
log "fixing rosidl_generator_py CMake include paths"
"${VENV}/bin/python" - "${VENV}" <<'PY'
import glob
import re
import sys
import sysconfig

import numpy

prefix = sys.argv[1]
py_inc = sysconfig.get_paths()['include']
np_inc = numpy.get_include()
pattern = re.compile(r'/opt/python/cp3\d+-cp3\d+[^;"]*')


def fix(match):
    path = match.group(0)
    if '/numpy/' in path:
        return np_inc
    if re.search(r'/include/python3\.\d+$', path):
        return py_inc
    return path


count = 0
for f in glob.glob(f'{prefix}/share/*/cmake/*__rosidl_generator_pyExport.cmake'):
    with open(f) as fh:
        text = fh.read()
    new = pattern.sub(fix, text)
    if new != text:
        with open(f, 'w') as fh:
            fh.write(new)
        count += 1
print(f'[bootstrap] fixed {count} CMake export files', file=sys.stderr)
PY

mkdir -p "${STAMP_DIR}"
echo "${want}" > "${stamp}"
log "done"
