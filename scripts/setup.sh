#!/usr/bin/env bash
# Idempotent set-up of MGS Twin: a virtual environment in .venv with the pinned
# ROS 2 Jazzy wheels and Python dependencies, the mgs_interfaces package built
# with CMake and installed into the venv, and the project's packages installed
# editable. Each stage is skipped when its inputs have not changed.
#   scripts/setup.sh            run-time dependencies
#   scripts/setup.sh --test     also the test dependencies
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
VENV="$ROOT/.venv"
PY="$VENV/bin/python"
STAMPS="$VENV/.mgs-stamps"
want_test=0
[ "${1:-}" = "--test" ] && want_test=1

log() { printf '[setup] %s\n' "$*"; }
hash_of() { cat "$@" | sha256sum | cut -c1-16; }
fresh() { [ -f "$STAMPS/$1" ] && [ "$(cat "$STAMPS/$1")" = "$2" ]; }
mark() { mkdir -p "$STAMPS"; echo "$2" > "$STAMPS/$1"; }

if [ ! -x "$PY" ]; then
  log "creating the virtual environment in .venv"
  python3 -m venv "$VENV"
fi

# --- install: the whole wheel set pinned (issue 16 item 1) -------------------------------
# ros2_ws/constraints.txt pins every distribution of a fresh set-up, the transitive ros-*
# wheels and the build-only packages included (`pip freeze --all` of a fresh .venv made by
# this script; regenerate with scripts/freeze-constraints.sh after changing a requirements
# file). Every pip install below is constrained by it.
CONSTRAINTS="$ROOT/ros2_ws/constraints.txt"
pip_c=()
[ -f "$CONSTRAINTS" ] && pip_c=(-c "$CONSTRAINTS")
# --- end of the constraints block ------------------------------------------------------

reqs=(ros2_ws/requirements.txt)
[ $want_test = 1 ] && reqs+=(ros2_ws/requirements-test.txt)
for r in "${reqs[@]}"; do
  h=$(hash_of "$r" ros2_ws/constraints.txt)
  if ! fresh "$(basename "$r")" "$h"; then
    log "installing $r"
    "$PY" -m pip install -q --disable-pip-version-check "${pip_c[@]}" -r "$r"
    mark "$(basename "$r")" "$h"
  fi
done

# Interface packages: plain CMake against the wheels (notes/ros-wheels.md), each rebuilt when
# its sources or the wheel set change. build_interfaces PACKAGE STAMP
build_interfaces() {
  local pkg=$1 stamp=$2 h build py_inc np_inc
  h=$(hash_of src/$pkg/CMakeLists.txt src/$pkg/package.xml src/$pkg/msg/* src/$pkg/srv/* ros2_ws/requirements.txt)
  fresh "$stamp" "$h" && return 0
  log "building $pkg"
  py_inc=$("$PY" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
  np_inc=$("$PY" -c 'import numpy; print(numpy.get_include())')
  # Exported targets in the wheels name the wheel builder's include folders.
  { grep -rl "/opt/python/cp311-cp311" "$VENV/share" --include='*.cmake' 2>/dev/null || true; } | while read -r f; do
    sed -i -e "s#/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include#$np_inc#g" \
           -e "s#/opt/python/cp311-cp311/include/python3.11#$py_inc#g" "$f"
  done
  build="$ROOT/build/$pkg"
  rm -rf "$build"; mkdir -p "$build"
  (
    export AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV"
    export PATH="$VENV/bin:$PATH"
    cmake -S src/$pkg -B "$build" -DCMAKE_INSTALL_PREFIX="$VENV" \
      -DPython3_EXECUTABLE="$PY" -DBUILD_TESTING=OFF -DCMAKE_BUILD_TYPE=Release > "$build/cmake.log" 2>&1 \
      || { cat "$build/cmake.log"; exit 1; }
    cmake --build "$build" -j2 > "$build/build.log" 2>&1 || { tail -50 "$build/build.log"; exit 1; }
    cmake --install "$build" > "$build/install.log" 2>&1 || { tail -20 "$build/install.log"; exit 1; }
  )
  mark "$stamp" "$h"
}
build_interfaces mgs_interfaces interfaces
# rosbag2_interfaces (replay's services): rosbag2's own .srv/.msg, vendored in
# src/rosbag2_interfaces (VENDORED.md); the wheels do not ship it.
build_interfaces rosbag2_interfaces rosbag2_interfaces

h=$(hash_of src/*/setup.py src/*/package.xml)
if ! fresh packages "$h"; then
  log "installing the project's packages (editable)"
  for p in mgs_controller mgs_motor mgs_gearbox mgs_monitor mgs_twin; do
    "$PY" -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e "src/$p"
  done
  mark packages "$h"
fi
log "ready: $VENV"
