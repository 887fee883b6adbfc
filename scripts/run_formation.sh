#!/usr/bin/env bash
# The main job: run the formation as one process per node, started with `ros2 run`.
#
#   scripts/run_formation.sh [CONFIG] [--lockstep] [--duration S] [--out DIR]
#                            [--no-record] [--no-analyze] [--timeout S]
#                            [--single-process | --processes N] [--executor events|single|multi]
#                            [--foxglove [PORT]] [--force] [-p NAME:=VALUE ...]
#
# CONFIG defaults to config/example2_pentagon.yaml (Example 2). Starts the checker, the recorder,
# the virtual leader, one robot_sim + follower_controller per follower (namespace /<name>), and in
# lockstep the lockstep_clock; all logs go to DIR/logs. Stops everything cleanly on Ctrl-C or at
# the end of the duration, then analyses the bag (DIR/report). Exits non-zero if a node died or
# failed. Sets up on first use. --single-process runs every node in one process instead
# (executable `formation`): cheaper with many followers on few cores. --processes N runs a ground
# station process (leader, checker, recorder) and N robot processes sharing the followers, as on
# separate machines. --executor picks the rclpy executor of every process (default events:
# rclpy's C++ events executor, the cheapest). --foxglove [PORT] also starts foxglove_bridge, a
# Foxglove WebSocket server for a live view (default port 8765). An existing --out is refused
# unless --force (which replaces its bag, logs, report and summary). -p NAME:=VALUE goes to
# every node. A progress line every 10 s; the last line says ok or what failed.
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
CONFIG="$ROOT/config/example2_pentagon.yaml"
MODE=realtime
DURATION=""
OUT=""
RECORD=1
ANALYZE=1
TIMEOUT=""
SINGLE=0
EXECUTOR=events
PROCESSES=0
FOXGLOVE=""
FORCE=0
declare -a EXTRA=()
usage() { sed -n '2,18p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }
while [ $# -gt 0 ]; do
    case "$1" in
        --lockstep) MODE=lockstep ;;
        --realtime) MODE=realtime ;;
        --duration) DURATION="${2:?--duration needs seconds}"; shift ;;
        --out) OUT="${2:?--out needs a directory}"; shift ;;
        --timeout) TIMEOUT="${2:?--timeout needs seconds}"; shift ;;
        --no-record) RECORD=0 ;;
        --force) FORCE=1 ;;
        --no-analyze) ANALYZE=0 ;;
        --single-process) SINGLE=1 ;;
        --processes) PROCESSES="${2:?--processes needs a number}"; shift ;;
        -p) EXTRA+=(-p "${2:?-p needs NAME:=VALUE}"); shift ;;
        --executor) EXECUTOR="${2:?--executor needs events, single or multi}"; shift ;;
        --foxglove)
            FOXGLOVE=8765
            if [[ "${2:-}" =~ ^[0-9]+$ ]]; then FOXGLOVE="$2"; shift; fi ;;
        -h|--help) usage; exit 0 ;;
        -*) echo "run_formation.sh: unknown option $1" >&2; usage >&2; exit 2 ;;
        *) CONFIG="$1" ;;
    esac
    shift
done
[ -f "$CONFIG" ] || { echo "run_formation.sh: config $CONFIG not found" >&2; exit 2; }
[ -z "$FOXGLOVE" ] || [ "$FOXGLOVE" -le 65535 ] ||
    { echo "run_formation.sh: --foxglove $FOXGLOVE: a port number (0..65535)" >&2; exit 2; }
[[ "$PROCESSES" =~ ^[0-9]+$ ]] ||
    { echo "run_formation.sh: --processes $PROCESSES: a number of robot processes" >&2; exit 2; }
case "$EXECUTOR" in events|single|multi) ;; *)
    echo "run_formation.sh: --executor $EXECUTOR: must be events, single or multi" >&2; exit 2 ;;
esac
# shellcheck disable=SC1091
source "$ROOT/scripts/formation_lib.sh"
# Arguments are data: checked here, passed on as arguments, never pasted into code.
[ -z "$DURATION" ] || fc_positive_seconds run_formation.sh --duration "$DURATION"
[ -z "$TIMEOUT" ] || fc_positive_seconds run_formation.sh --timeout "$TIMEOUT"
[ "$PROCESSES" -gt 0 ] && SINGLE=1
CONFIG="$(cd "$(dirname "$CONFIG")" && pwd)/$(basename "$CONFIG")"

"$ROOT/scripts/setup.sh" || exit 1
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"

# Followers and duration come from the config, through the same parser as everything else.
fc_read_config run_formation.sh "$CONFIG"
DURATION="${DURATION:-$CONFIG_DURATION}"
DURATION_CEIL=$(fc_ceil "$DURATION")
if [ -z "$TIMEOUT" ]; then
    TIMEOUT=$(python3 -c 'import sys; print(int(max(120, 20 * float(sys.argv[1]))))' "$DURATION")
fi
TIMEOUT=$(fc_ceil "$TIMEOUT")
# Every -p option is checked by the nodes' own argument check before anything starts.
for p in ${EXTRA[@]+"${EXTRA[@]}"}; do
    [ "$p" = -p ] && continue
    python -c 'import sys
from formation_control.core.config.parser import known_option, unknown_key_error
name = sys.argv[1].split(":=", 1)[0]
if ":=" not in sys.argv[1] or not known_option(name):
    rule = unknown_key_error(name, None).rule if ":=" in sys.argv[1] else "needs NAME:=VALUE"
    sys.exit(f"run_formation.sh: -p {sys.argv[1]}: {rule}")' "$p" || exit 2
done
IFS=',' read -r -a FOLLOWER_LIST <<<"$FOLLOWERS"
if [ "$SINGLE" = 0 ] && [ "${#FOLLOWER_LIST[@]}" -gt $((5 * $(nproc))) ]; then
    echo "run_formation: hint: ${#FOLLOWER_LIST[@]} followers as $((2 * ${#FOLLOWER_LIST[@]} + 3))" \
         "processes on $(nproc) cores may not all start in time; --single-process or" \
         "--processes N run them in fewer processes" >&2
fi
fc_isolate run_formation.sh
# single-host layouts keep discovery on this machine
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
OUT="${OUT:-$ROOT/runs/$(date +%Y%m%d-%H%M%S)-$(basename "$CONFIG" .yaml)-$MODE}"
if [ -e "$OUT" ] && [ "$FORCE" = 0 ]; then
    echo "run_formation.sh: --out $OUT exists; name a new folder, or --force to replace its" \
         "run" >&2
    exit 2
fi
if [ -e "$OUT" ]; then      # --force: only what a run writes there
    rm -rf "$OUT/bag" "$OUT/logs" "$OUT/report" "$OUT/checker_summary.json" "$OUT/run.json" ||
        exit 1
fi
mkdir -p "$OUT/logs" || exit 1
OUT="$(cd "$OUT" && pwd)"
if [ "$PROCESSES" -gt 0 ]; then LAYOUT="ground station + $PROCESSES robot processes"
elif [ "$SINGLE" = 1 ]; then LAYOUT="single process"
else LAYOUT="one process per node"; fi
echo "run_formation: $(basename "$CONFIG"), $MODE, ${DURATION} s, $LAYOUT, followers:" \
     "${FOLLOWERS:-none}"
echo "run_formation: output in $OUT (ROS_DOMAIN_ID=$ROS_DOMAIN_ID)"
# what was run, for the report (run.json here, and recorded with the bag)
COMMIT=$(git -C "$ROOT" rev-parse --short HEAD 2>/dev/null || echo unknown)
[ "$COMMIT" != unknown ] && [ -n "$(git -C "$ROOT" status --porcelain -uno 2>/dev/null)" ] &&
    COMMIT="$COMMIT (with uncommitted changes)"
RUN_INFO=$(python3 -c 'import json, sys
keys = ("config", "config_path", "time_mode", "layout", "duration", "commit", "date",
        "followers", "ros_domain_id")
print(json.dumps(dict(zip(keys, sys.argv[1:]))))' "$(basename "$CONFIG")" "$CONFIG" "$MODE" \
    "$LAYOUT" "$DURATION" "$COMMIT" "$(date -u +%Y-%m-%dT%H:%M:%SZ)" "$FOLLOWERS" \
    "$ROS_DOMAIN_ID")
echo "$RUN_INFO" >"$OUT/run.json"

COMMON=(--params-file "$CONFIG" -p "time_mode:=$MODE" -p "executor:=$EXECUTOR" ${EXTRA[@]+"${EXTRA[@]}"})
[ "$MODE" = lockstep ] && COMMON+=(-p use_sim_time:=true)
declare -a PIDS=() NAMES=()
start() {   # start NAME EXE [ros args...]
    local name="$1" exe="$2"; shift 2
    ros2 run formation_control "$exe" --ros-args "${COMMON[@]}" "$@" \
        >"$OUT/logs/$name.log" 2>&1 &
    PIDS+=("$!"); NAMES+=("$name")
}
alive() { kill -0 "$1" 2>/dev/null; }
STATUS=0
CHECKER_LINE=""
BAG_LINE=""
CHECKER_BAD=0
BAG_INCOMPLETE=0
declare -a FAILURES=()
fail_run() { echo "run_formation: $1" >&2; FAILURES+=("$1"); STATUS=1; }   # fail_run REASON
declare -A EXIT_CODE=()
# SIGTERM, not SIGINT: a job a script starts in the background has SIGINT ignored until the node
# installs its handler, so a stop early in start-up went unheard (the node ran on); SIGTERM stops
# such a node at once and a running one as cleanly as SIGINT (summaries written, bag closed).
stop_all() {   # SIGTERM the publishers first, then checker + recorder, then wait, then kill
    local i pid deadline
    for i in "${!PIDS[@]}"; do
        case "${NAMES[$i]}" in checker|recorder) ;; *) alive "${PIDS[$i]}" && kill -TERM "${PIDS[$i]}" ;; esac
    done
    sleep 1
    for i in "${!PIDS[@]}"; do
        case "${NAMES[$i]}" in checker|recorder) alive "${PIDS[$i]}" && kill -TERM "${PIDS[$i]}" ;; esac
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
        EXIT_CODE["${NAMES[$i]}"]=$?
    done
}
INTERRUPTED=0
trap 'INTERRUPTED=1' INT TERM

# the leader writes this file at t = 0: what the realtime wait below waits for
READY_FILE="$OUT/logs/leader_started.json"
if [ "$SINGLE" = 1 ]; then
    ARGS=(-p "summary_path:=$(fc_yaml_str "$OUT/checker_summary.json")"
          -p "run_duration:=$DURATION" -p wait_for_graph:=true
          -p "wait_for_nodes:=[checker$([ "$RECORD" = 1 ] && echo ', recorder')]"
          -p "ready_file:=$(fc_yaml_str "$READY_FILE")")
    [ "$RECORD" = 1 ] && ARGS+=(-p "output:=$(fc_yaml_str "$OUT/bag")"
                                -p "run_info:=$(fc_yaml_str "$RUN_INFO")")
    if [ "$PROCESSES" -gt 0 ] && [ -n "$FOLLOWERS" ]; then
        # robot processes first (the ground station, started last, is the one the end waits on)
        fc_deal_followers "$PROCESSES"
        for h in "${!HOSTED[@]}"; do
            start "robots$((h + 1))" formation -p host_leader:=false -p host_checker:=false \
                -p "host_followers:=${HOSTED[h]}"
        done
        ARGS+=(-p host_followers:=none)
        echo "run_formation: ground station + ${#HOSTED[@]} robot processes:" \
             "$(printf '[%s] ' "${HOSTED[@]}")"
    fi
    start formation formation "${ARGS[@]}"
else
start checker checker -p "summary_path:=$(fc_yaml_str "$OUT/checker_summary.json")"
if [ "$RECORD" = 1 ]; then
    start recorder recorder -p "output:=$(fc_yaml_str "$OUT/bag")" \
        -p "run_info:=$(fc_yaml_str "$RUN_INFO")"
fi
for f in "${FOLLOWER_LIST[@]}"; do
    start "$f.robot_sim" robot_sim -r "__ns:=/$f"
    start "$f.follower_controller" follower_controller -r "__ns:=/$f"
done
if [ "$MODE" = lockstep ]; then
    WAIT_FOR="checker"; [ "$RECORD" = 1 ] && WAIT_FOR="checker, recorder"
    # t = 0 only once the checker and the recorder listen to every robot: nothing is missed
    start lockstep_clock lockstep_clock -p "run_duration:=$DURATION" \
        -p "wait_for_nodes:=[$WAIT_FOR]"
fi
if [ "$MODE" = realtime ]; then
    # t = 0 once every robot's nodes, the checker and the recorder are wired up
    LISTENERS="checker"; [ "$RECORD" = 1 ] && LISTENERS="checker, recorder"
    start virtual_leader virtual_leader -p wait_for_graph:=true \
        -p "wait_for_nodes:=[$LISTENERS]" -p "ready_file:=$(fc_yaml_str "$READY_FILE")"
else
    start virtual_leader virtual_leader -p "ready_file:=$(fc_yaml_str "$READY_FILE")"
fi
fi

LEADER_PID="${PIDS[-1]}"       # the leader (or the formation process): started last so far
if [ -n "$FOXGLOVE" ]; then
    start foxglove_bridge foxglove_bridge -p "port:=$FOXGLOVE"
    echo "run_formation: live view: ws://127.0.0.1:$FOXGLOVE (Foxglove: Open connection ->" \
         "Foxglove WebSocket; layout: foxglove_layout $(basename "$CONFIG"))"
fi
# Realtime: the duration counts from the leader's t = 0 (it waits until the graph is wired).
if [ "$MODE" = realtime ]; then
    LEADER_LOG="$OUT/logs/virtual_leader.log"; [ "$SINGLE" = 1 ] && LEADER_LOG="$OUT/logs/formation.log"
    ready_by=$((SECONDS + ${START_TIMEOUT:-180}))
    waiting_since=$SECONDS
    echo "run_formation: starting $((2 * ${#FOLLOWER_LIST[@]} + 3)) nodes; t = 0 once every" \
         "one is wired up (at most ${START_TIMEOUT:-180} s)"
    until [ -f "$READY_FILE" ]; do
        if [ $(((SECONDS - waiting_since) % 10)) = 9 ] && [ "$SECONDS" != "${said:-}" ]; then
            said=$SECONDS
            echo "run_formation: waiting for every node before t = 0" \
                 "($((SECONDS - waiting_since + 1)) s)"
        fi
        if [ $SECONDS -ge $ready_by ] || ! alive "$LEADER_PID" || [ $INTERRUPTED = 1 ]; then
            [ $INTERRUPTED = 1 ] || {
                waiting=$(grep 'waiting before' "$LEADER_LOG" | tail -n 1)
                fail_run "the leader did not start (graph incomplete): ${waiting#*]: }"; }
            break
        fi
        sleep 0.2
    done
fi
# Wait for the end: lockstep_clock exiting (lockstep) or the duration (realtime).
T0=$SECONDS
LAST_PROGRESS=$SECONDS
FINISHED=0
CLOCK_LOG="$OUT/logs/lockstep_clock.log"; CHECKER_LOG="$OUT/logs/checker.log"
[ "$SINGLE" = 1 ] && CLOCK_LOG="$OUT/logs/formation.log" && CHECKER_LOG="$OUT/logs/formation.log"
progress() {   # a line: simulated time, real-time factor, violation episodes so far
    local t wall=$((SECONDS - T0)) violations
    if [ "$MODE" = lockstep ] && [ "${1:-}" = final ]; then
        t="$DURATION"                  # every step done
    elif [ "$MODE" = lockstep ]; then
        t=$(grep -o 'progress: t = [0-9.]*' "$CLOCK_LOG" 2>/dev/null | tail -n 1)
        t="${t##* }"
        [ -n "$t" ] || { echo "run_formation: waiting for every node before t = 0"; return; }
    else
        t="$wall.0"
    fi
    violations=$(grep -c 'rad/s > w_max' "$CHECKER_LOG" 2>/dev/null)
    echo "run_formation: t = $t / $DURATION s (real-time factor" \
         "$(python3 -c 'import sys; print(f"{float(sys.argv[1]) / max(int(sys.argv[2]), 1):.1f}")' \
            "$t" "$wall"), violations so far: ${violations:-0})"
}
if [ "$MODE" = realtime ]; then
    echo "run_formation: running $DURATION s of wall time (until about" \
         "$(date -u -d "+$DURATION_CEIL seconds" +%H:%M:%S) UTC), then the report"
else
    echo "run_formation: lockstep: $DURATION s of simulated time, as fast as the nodes go" \
         "(at most $TIMEOUT s of wall time); a line every 10 s says how fast"
fi
while [ $INTERRUPTED = 0 ] && [ $STATUS = 0 ]; do
    for i in "${!PIDS[@]}"; do
        if ! alive "${PIDS[$i]}"; then
            wait "${PIDS[$i]}"; code=$?
            if [ $code = 0 ] && [ "$MODE" = lockstep ] && { [ "${NAMES[$i]}" = lockstep_clock ] ||
                    [ "${NAMES[$i]}" = formation ]; }; then FINISHED=1; break 2; fi
            # Ctrl-C in a terminal reaches every node at once; bash runs our trap only after
            # its current command, so give it a moment before calling this a death
            sleep 0.5
            [ $INTERRUPTED = 1 ] && break 2
            tail -n 5 "$OUT/logs/${NAMES[$i]}.log" >&2
            fail_run "${NAMES[$i]} died (exit $code), see $OUT/logs/${NAMES[$i]}.log"
            break 2
        fi
    done
    if [ "$MODE" = realtime ] && [ $((SECONDS - T0)) -ge "$DURATION_CEIL" ]; then FINISHED=1; break; fi
    if [ $((SECONDS - T0)) -ge "$TIMEOUT" ]; then
        fail_run "timeout after $TIMEOUT s (lockstep stalled?)"; break
    fi
    if [ $((SECONDS - LAST_PROGRESS)) -ge 10 ]; then progress; LAST_PROGRESS=$SECONDS; fi
    sleep 0.2
done
# where it ended, and how fast (also for a run shorter than the 10 s between progress lines)
[ $FINISHED = 1 ] && progress final
[ $INTERRUPTED = 1 ] && echo "run_formation: interrupted, stopping every node"
stop_all
for i in "${!NAMES[@]}"; do
    name="${NAMES[$i]}"; code="${EXIT_CODE[$name]:-0}"
    # 130/143: stopped by our SIGINT before rclpy's handler was installed
    if [ "$code" = 14 ]; then      # the node's own teardown alarm, after saving everything
        echo "run_formation: warning: $name hung in rclpy's teardown after saving" \
             "everything and ended by its 5 s alarm (exit 14)" >&2
        continue
    fi
    if [ "$code" != 0 ] && [ "$code" != 130 ] && [ "$code" != 143 ]; then
        { [ "$name" = lockstep_clock ] || [ "$name" = formation ]; } && [ $FINISHED = 1 ] &&
            [ "$code" = 0 ] && continue
        # the cause, as the node said it (a full disk, a graph that never completed, ...)
        cause=$(grep -E '\[(ERROR|FATAL)\]|invalid (parameter|argument)' "$OUT/logs/$name.log" \
                | tail -n 1)
        fail_run "$name exited with status $code${cause:+: ${cause#*]: }} (log: $OUT/logs/$name.log)"
    fi
done
if [ -f "$OUT/checker_summary.json" ]; then
    python -m formation_control.analysis.checker_line "$OUT/checker_summary.json" \
        >"$OUT/logs/checker_line.txt" || CHECKER_BAD=1
    [ "$CHECKER_BAD" = 1 ] && fail_run "the checker summary is unreadable"
    CHECKER_LINE=$(cat "$OUT/logs/checker_line.txt")
    echo "run_formation: checker: $CHECKER_LINE"
elif [ $INTERRUPTED = 0 ]; then
    fail_run "no checker summary was written (see $OUT/logs/)"
fi
if [ "$RECORD" = 1 ] && [ -f "$OUT/bag/metadata.yaml" ] && [ $INTERRUPTED = 0 ]; then
    # nothing lost: every robot's state and command topic is in the bag
    python - "$OUT/bag/metadata.yaml" "$FOLLOWERS" "$OUT/checker_summary.json" "$MODE" \
        >"$OUT/logs/bag_line.txt" <<'PY' || BAG_INCOMPLETE=1
import json, sys, yaml
info = yaml.safe_load(open(sys.argv[1]))['rosbag2_bagfile_information']
counts = {t['topic_metadata']['name']: t['message_count']
          for t in info['topics_with_message_count']}
followers = [f for f in sys.argv[2].split(',') if f]
need = ['/formation/leader_pose', '/formation/leader/odom'] + [
    f'/{f}/{kind}' for f in followers for kind in ('odom', 'cmd_vel')]
empty = [t for t in need if not counts.get(t)]
if empty:
    sys.exit('run_formation: the bag has no message on ' + ', '.join(empty)
             + ' (the recorder never matched their publishers)')
# lost: commands the checker saw that the bag does not hold. Lockstep only: there both count
# exactly one command per step; in realtime a follower holds still (zero commands) until the
# leader's t = 0, and the checker may hear more of those than the recorder, which is no loss.
if sys.argv[4] != 'lockstep':
    sys.exit(0)
try:
    robots = json.load(open(sys.argv[3]))['robots']
except (OSError, ValueError, KeyError):
    robots = {}
short = {f: robots[f]['commands'] - counts.get(f'/{f}/cmd_vel', 0) for f in followers
         if isinstance(robots.get(f), dict) and 'commands' in robots[f]}
short = {f: n for f, n in short.items() if n > 0}
if short:
    print(f'{sum(short.values())} commands missing from the bag ('
          + ', '.join(f'{f}: {n}' for f, n in short.items()) + ')')
PY
    BAG_LINE=$(cat "$OUT/logs/bag_line.txt" 2>/dev/null)
    [ -n "$BAG_LINE" ] && echo "run_formation: recorder: $BAG_LINE" >&2
    [ "$BAG_INCOMPLETE" = 1 ] && { FAILURES+=("messages missing from the bag"); STATUS=1; }
fi
if [ "$RECORD" = 1 ] && [ "$ANALYZE" = 1 ] && [ -d "$OUT/bag" ]; then
    # the config recorded with the bag: the file plus every -p override of the run
    if ros2 run formation_control analyze "$OUT/bag" --out "$OUT/report" \
            >"$OUT/logs/analyze.log" 2>&1; then
        if [ $STATUS = 0 ]; then
            echo "run_formation: report in $OUT/report (summary.json, report.md, figures)"
        else
            echo "run_formation: report of the failed run in $OUT/report"
        fi
    else
        fail_run "analyze failed, see $OUT/logs/analyze.log"
    fi
fi
[ $INTERRUPTED = 1 ] && [ $STATUS = 0 ] && STATUS=130
# the last line tells the truth: ok, interrupted, or every failure
if [ $STATUS = 0 ]; then
    echo "run_formation: ok (exit 0); checker: ${CHECKER_LINE:-no summary}${BAG_LINE:+; $BAG_LINE}"
elif [ $STATUS = 130 ]; then
    echo "run_formation: interrupted (exit 130)"
else
    more=""; [ "${#FAILURES[@]}" -gt 1 ] && more=" (and $((${#FAILURES[@]} - 1)) more above)"
    echo "run_formation: FAILED (exit $STATUS): ${FAILURES[0]:-see above}$more"
fi
exit $STATUS
