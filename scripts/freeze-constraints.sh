#!/usr/bin/env bash
# Regenerate ros2_ws/constraints.txt: the pins of every distribution that a fresh
# `scripts/setup.sh --test` installs (run-time, test and build-only packages, the
# transitive ros-* wheels), as `pip freeze --all` of a venv made from scratch.
# The project's own packages (editable) and pip itself are left out.
set -euo pipefail
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
python3 -m venv "$tmp/venv"
"$tmp/venv/bin/python" -m pip install -q --disable-pip-version-check \
  -r ros2_ws/requirements.txt -r ros2_ws/requirements-test.txt
{
  echo "# Pins of the whole wheel set of a fresh set-up (scripts/freeze-constraints.sh writes this file;"
  echo "# scripts/setup.sh installs with -c ros2_ws/constraints.txt). Run-time, test and build-only"
  echo "# distributions, the transitive ros-* wheels included; not the project's own packages, not pip."
  "$tmp/venv/bin/python" -m pip freeze --all --disable-pip-version-check | grep -v -E '^(pip|mgs[-_][a-z_]+)==' | LC_ALL=C sort -f
} > ros2_ws/constraints.txt
echo "wrote ros2_ws/constraints.txt ($(grep -vc '^#' ros2_ws/constraints.txt) pins)"
