#!/usr/bin/env bash
# The test command: sets up on first use, then flake8 (99 columns), mypy --strict on the whole
# package (setup.cfg says what of rclpy it lets pass), pytest over the three tiers of test/:
# unit (no ROS graph), ros (nodes in one process), system (scripts, multi-process runs).
#   scripts/test.sh            everything (the README's test command, and CI)
#   scripts/test.sh --unit     flake8 and the unit tier only: an answer in about a minute
# Further arguments go to pytest (e.g. scripts/test.sh -k sweep -x).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
TIERS=(test)
UNIT=0
if [ "${1:-}" = --unit ]; then
    UNIT=1
    TIERS=(test/unit)
    shift
fi
scripts/setup.sh
[ "$UNIT" = 1 ] || scripts/host_tools.sh   # iptables for the network-namespace test, when root
# shellcheck disable=SC1091
source scripts/env.sh
echo "== flake8"
flake8 formation_control test scripts/ros2_fallback/ros2 scripts/option_table.py benchmarks
if [ "$UNIT" = 0 ]; then
    echo "== mypy --strict (formation_control)"
    mypy --strict formation_control
fi
echo "== pytest ${TIERS[*]}"
python -m pytest -q "${TIERS[@]}" "$@"
