#!/usr/bin/env bash
# The whole test suite in two phases (what `make test` runs; arguments go to both phases):
#   1. every test not marked `serial`, on two pytest-xdist workers (they are CPU-bound batch runs,
#      short ROS runs on private domains and file checks: two cores serve them at once);
#   2. the tests marked `serial` (tests/conftest.py SERIAL_FILES: real time, wall-clock deadlines,
#      their own pytest -n 2 or pip install), one at a time, with the machine to themselves.
# MARK="not slow" narrows both phases (make test-fast). Exit status: the first failing phase's
# (a phase that selects no test, pytest's 5, counts as passed). Each phase lists its 15 slowest
# tests (the suite's budget is 15 minutes on a 2-core machine).
set -uo pipefail
cd "$(dirname "$0")/.."
export ROS_LOG_DIR="${ROS_LOG_DIR:-$PWD/build/ros_log}"
PY=.venv/bin/python
mark="${MARK:-}"
and() { if [ -n "$mark" ]; then echo "($mark) and $1"; else echo "$1"; fi; }
status=0
"$PY" -m pytest -n 2 -m "$(and "not serial")" --durations=15 "$@"
rc=$?; [ $rc -eq 5 ] && rc=0; [ $rc -ne 0 ] && status=$rc
"$PY" -m pytest -m "$(and "serial")" --durations=15 "$@"
rc=$?; [ $rc -eq 5 ] && rc=0; [ $rc -ne 0 ] && [ $status -eq 0 ] && status=$rc
exit $status
