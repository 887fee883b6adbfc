#!/usr/bin/env bash
# The test command: sets up on first use, then flake8 (99 columns), mypy --strict on the whole
# package (setup.cfg says what of rclpy it lets pass), pytest.
# Extra arguments go to pytest (e.g. scripts/test.sh -k core -x).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
scripts/setup.sh
scripts/host_tools.sh   # iptables for the network-namespace test, when root (else it skips)
# shellcheck disable=SC1091
source scripts/env.sh
echo "== flake8"
flake8 formation_control test scripts/ros2_fallback/ros2
echo "== mypy --strict (formation_control)"
mypy --strict formation_control
echo "== pytest"
python -m pytest -q test "$@"
