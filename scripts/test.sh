#!/usr/bin/env bash
# The test command: sets up on first use, then flake8 (99 columns), mypy --strict on the whole
# package (setup.cfg says what of rclpy it lets pass), pytest over the three tiers of test/:
# unit (no ROS graph), ros (nodes in one process), system (scripts, multi-process runs).
#   scripts/test.sh            everything (the README's test command, and CI)
#   scripts/test.sh --unit     flake8 and the unit tier (on two workers): an answer in a minute
# Further arguments go to pytest (e.g. scripts/test.sh -k sweep -x).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
UNIT=0
if [ "${1:-}" = --unit ]; then
    UNIT=1
    shift
fi
scripts/setup.sh
[ "$UNIT" = 1 ] || scripts/host_tools.sh   # iptables for the network-namespace test, when root
# shellcheck disable=SC1091
source scripts/env.sh
echo "== flake8"
flake8 formation_control test scripts/ros2_fallback/ros2 scripts/option_table.py \
    scripts/warm_caches.py benchmarks
mypy_pid=
if [ "$UNIT" = 0 ]; then
    # beside the tests, at the lowest priority (nice 19: about 1/70 of a contended core), so
    # that it takes the cycles the tests leave idle (a realtime test mostly waits) instead of
    # theirs (40 s of CPU on a fresh clone); its verdict comes after the last tier
    mypy_log="$(mktemp)"
    nice -n 19 mypy --strict formation_control >"$mypy_log" 2>&1 &
    mypy_pid=$!
fi
# the unit tier needs no ROS graph and no wall clock: --unit runs it alone on two workers
# (pytest-xdist). The full run takes it with the tests of the ros and system tiers marked
# untimed (lockstep runs, refusals, CLIs: their results do not depend on timing) on three
# workers, each on DDS domains of its own: a run waits on discovery and start-up about 8 s of
# its 10-20 s, and unit tests fill the idle core (196 s against 66 + 148 s apart). The system
# tests go first, so that the longest (the shared Example 2 and 3 runs) start at once. Then the
# others (realtime rates, deadlines and timeouts must have the cores), see below.
status=0
selected=0
tier() {   # tier ARGS...: one pytest run; 5 (nothing selected, e.g. -m ros here) is no failure
    local code=0
    python -m pytest -q "$@" || code=$?
    if [ "$code" = 5 ]; then return 0; fi
    selected=1
    [ "$code" = 0 ] || status=$code
}
if [ "$UNIT" = 1 ]; then
    echo "== pytest test/unit (2 workers)"
    tier -n 2 test/unit "$@"
else
    echo "== pytest test/unit, and the untimed tests of test/ros test/system (3 workers)"
    tier -n 3 --dist loadgroup --batch untimed --durations=8 test/system test/ros test/unit "$@"
    # the timed tests of test/ros (a few nodes in one process each) two at a time: each has a
    # core, more than beside two busy processes, where they pass; those of test/system (whole
    # formations of 13 processes, network namespaces) one at a time
    echo "== pytest test/ros: timed (2 workers)"
    tier -n 2 --batch timed --durations=8 test/ros "$@"
    echo "== pytest test/system: timed (one at a time)"
    tier --batch timed --durations=8 test/system "$@"
    echo "== mypy --strict (formation_control)"
    mypy_code=0
    if kill -0 "$mypy_pid" 2>/dev/null; then
        # still at nice 19 when the tests are done: the machine is busy with other work, and
        # at 1/70 of a core it would take most of an hour more; it runs again at the tests'
        # own priority (an unprivileged process cannot lower its nice value)
        kill "$mypy_pid" 2>/dev/null || true
        wait "$mypy_pid" 2>/dev/null || true
        echo "test.sh: mypy had not finished beside the tests: run again at their priority"
        mypy --strict formation_control >"$mypy_log" 2>&1 || mypy_code=$?
    else
        wait "$mypy_pid" || mypy_code=$?
    fi
    cat "$mypy_log"
    rm -f "$mypy_log"
    [ "$mypy_code" = 0 ] || status=$mypy_code
fi
[ "$selected" = 1 ] || { echo "test.sh: no test selected" >&2; exit 5; }
exit $status
