#!/usr/bin/env bash
# The main job: run the formation as one process per node, started with `ros2 run`.
#
#   scripts/run_formation.sh [CONFIG] [--lockstep] [--duration S] [--out DIR]
#                            [--no-record] [--no-analyze] [--no-plots] [--timeout S]
#                            [--single-process | --processes N] [--executor events|single|multi]
#                            [--foxglove [PORT]] [--force] [-p NAME:=VALUE ...]
#
# CONFIG defaults to config/example2_pentagon.yaml (Example 2). Starts the checker, the recorder,
# the virtual leader, one robot_sim + follower_controller per follower (namespace /<name>), and in
# lockstep the lockstep_clock; all logs go to DIR/logs. Stops everything cleanly on Ctrl-C or at
# the end of the duration, then analyses the bag (DIR/report; --no-plots: metrics and report
# without the figures, several seconds less). Exits non-zero if a node died or
# failed. Sets up on first use. --single-process runs every node in one process instead
# (executable `formation`): cheaper with many followers on few cores. --processes N runs a ground
# station process (leader, checker, recorder) and N robot processes sharing the followers, as on
# separate machines. --executor picks the rclpy executor of every process (default events:
# rclpy's C++ events executor, the cheapest). --foxglove [PORT] also starts foxglove_bridge, a
# Foxglove WebSocket server for a live view (default port 8765). An existing --out is refused
# unless --force (which replaces its bag, logs, report and summary). -p NAME:=VALUE goes to
# every node. A progress line every 10 s; the last line says ok or what failed.
#
# This script starts and stops the processes; what they are, the checks of the arguments, the
# domain, the progress and the verdict are Python (formation_control/runs, unit-tested).
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
for arg in "$@"; do
    case "$arg" in -h|--help) sed -n '2,21p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    esac
done
"$ROOT/scripts/setup.sh" || exit 1
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
# shellcheck disable=SC1091
source "$ROOT/scripts/formation_lib.sh"
FC_PY=(python -m formation_control.runs)
# every argument and the config checked before anything starts; then a domain of the run's own
"${FC_PY[@]}" plan --check "$ROOT" "$@" || exit $?
fc_isolate run_formation.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
PLAN=$("${FC_PY[@]}" plan "$ROOT" "$@") || exit $?
eval "$PLAN"                   # NAME=value lines, every value quoted by the plan
printf '%s\n' "${ANNOUNCE[@]}"

declare -a PIDS=() NAMES=() FAILURES=() EXITS=()
alive() { kill -0 "$1" 2>/dev/null; }
fail_run() { echo "run_formation: $1" >&2; FAILURES+=(--failure "$1"); }
for i in "${!LAUNCH_NAMES[@]}"; do
    declare -n launch_args="LAUNCH_ARGS_$i"
    ros2 run formation_control "${LAUNCH_EXES[$i]}" --ros-args "${launch_args[@]}" \
        >"$OUT/logs/${LAUNCH_NAMES[$i]}.log" 2>&1 &
    PIDS+=("$!"); NAMES+=("${LAUNCH_NAMES[$i]}")
    [ "${LAUNCH_NAMES[$i]}" = "$LEADER_NAME" ] && LEADER_PID=$!
    unset -n launch_args
done
[ -n "$LIVE_VIEW" ] && echo "$LIVE_VIEW"
is_listener() { [[ " ${LISTENERS[*]} " == *" $1 "* ]]; }
# SIGTERM, not SIGINT: a job a script starts in the background has SIGINT ignored until the node
# installs its handler; SIGTERM stops it at once, and a running node as cleanly as SIGINT.
stop_all() {   # SIGTERM the publishers first, then checker + recorder, then wait, then kill
    local i pid deadline
    for i in "${!PIDS[@]}"; do
        is_listener "${NAMES[$i]}" || { alive "${PIDS[$i]}" && kill -TERM "${PIDS[$i]}"; }
    done
    sleep 1
    for i in "${!PIDS[@]}"; do
        is_listener "${NAMES[$i]}" && alive "${PIDS[$i]}" && kill -TERM "${PIDS[$i]}"
    done
    deadline=$((SECONDS + 15))
    for i in "${!PIDS[@]}"; do
        pid="${PIDS[$i]}"
        while alive "$pid" && [ $SECONDS -lt $deadline ]; do sleep 0.1; done
        if alive "$pid"; then
            echo "run_formation: ${NAMES[$i]} did not stop, killing it (its Python stack is" \
                 "at the end of $OUT/logs/${NAMES[$i]}.log)" >&2
            kill -USR1 "$pid" 2>/dev/null; sleep 0.5
            kill -KILL "$pid" 2>/dev/null
        fi
        wait "$pid" 2>/dev/null
        EXITS+=(--exit "${NAMES[$i]}=$?")
    done
}
INTERRUPTED=0
trap 'INTERRUPTED=1' INT TERM
progress() { "${FC_PY[@]}" progress "$STEPPED" "$DURATION" $((SECONDS - T0)) "$CLOCK_LOG" \
                 "$CHECKER_LOG" "$@"; }
# Realtime: the duration counts from the leader's t = 0 (it waits until the graph is wired).
if [ "$STEPPED" = 0 ]; then
    ready_by=$((SECONDS + ${START_TIMEOUT:-180})); since=$SECONDS
    echo "run_formation: starting $NODE_COUNT nodes; t = 0 once every one is wired up (at" \
         "most ${START_TIMEOUT:-180} s)"
    until [ -f "$READY_FILE" ]; do
        if [ $(((SECONDS - since) % 10)) = 9 ] && [ "$SECONDS" != "${said:-}" ]; then
            said=$SECONDS
            echo "run_formation: waiting for every node before t = 0 ($((SECONDS - since + 1)) s)"
        fi
        if [ $SECONDS -ge $ready_by ] || ! alive "$LEADER_PID" || [ $INTERRUPTED = 1 ]; then
            [ $INTERRUPTED = 1 ] || {
                waiting=$(grep 'waiting before' "$LEADER_LOG" | tail -n 1)
                fail_run "the leader did not start (graph incomplete): ${waiting#*]: }"; }
            break
        fi
        sleep 0.2
    done
    echo "run_formation: running $DURATION s of wall time (until about" \
         "$(date -u -d "+$DURATION_CEIL seconds" +%H:%M:%S) UTC), then the report"
else
    echo "run_formation: lockstep: $DURATION s of simulated time, as fast as the nodes go" \
         "(at most $TIMEOUT s of wall time); a line every 10 s says how fast"
fi
# Wait for the end: the lockstep clock exiting (stepped) or the duration (realtime).
T0=$SECONDS; LAST_PROGRESS=$SECONDS; FINISHED=0
while [ $INTERRUPTED = 0 ] && [ ${#FAILURES[@]} = 0 ]; do
    for i in "${!PIDS[@]}"; do
        alive "${PIDS[$i]}" && continue
        wait "${PIDS[$i]}"; code=$?
        if [ $code = 0 ] && [[ " ${FINISHERS[*]} " == *" ${NAMES[$i]} "* ]]; then
            FINISHED=1; break 2
        fi
        # Ctrl-C in a terminal reaches every node at once; bash runs our trap only after its
        # current command, so give it a moment before calling this a death
        sleep 0.5
        [ $INTERRUPTED = 1 ] && break 2
        tail -n 5 "$OUT/logs/${NAMES[$i]}.log" >&2
        fail_run "${NAMES[$i]} died (exit $code), see $OUT/logs/${NAMES[$i]}.log"
        break 2
    done
    if [ "$STEPPED" = 0 ] && [ $((SECONDS - T0)) -ge "$DURATION_CEIL" ]; then FINISHED=1; break; fi
    if [ $((SECONDS - T0)) -ge "$TIMEOUT" ]; then
        fail_run "timeout after $TIMEOUT s (lockstep stalled?)"; break
    fi
    if [ $((SECONDS - LAST_PROGRESS)) -ge 10 ]; then progress; LAST_PROGRESS=$SECONDS; fi
    sleep 0.2
done
[ $FINISHED = 1 ] && progress final     # where it ended, and how fast
[ $INTERRUPTED = 1 ] && echo "run_formation: interrupted, stopping every node"
stop_all
"${FC_PY[@]}" finish "$OUT" "$STEPPED" "$FOLLOWERS" "$RECORD" "$ANALYZE" "$INTERRUPTED" \
    ${EXITS[@]+"${EXITS[@]}"} ${FAILURES[@]+"${FAILURES[@]}"}
exit $?
