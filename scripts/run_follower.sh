#!/usr/bin/env bash
# One follower by name: its robot_sim and follower_controller, in namespace /NAME, in the
# foreground (e.g. to restart one robot of a running formation, or to run it on another host).
#
#   scripts/run_follower.sh NAME [CONFIG] [--lockstep] [--sim-only | --controller-only]
#                           [-- ROS_ARGS...]
#
# CONFIG defaults to config/example2_pentagon.yaml. Extra ROS arguments after `--` go to both
# nodes (e.g. -- -p leader_timeout:=1.0). NAME must be a follower of CONFIG (else one line,
# exit 2). Ctrl-C stops both, and so does a node that fails; the exit status is non-zero if
# either node failed.
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
NAME=""
CONFIG="$ROOT/config/example2_pentagon.yaml"
MODE=realtime
WHICH="robot_sim follower_controller"
EXTRA=()
while [ $# -gt 0 ]; do
    case "$1" in
        --lockstep) MODE=lockstep ;;
        --sim-only) WHICH="robot_sim" ;;
        --controller-only) WHICH="follower_controller" ;;
        -h|--help) sed -n '2,11p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
        --) shift; EXTRA=("$@"); break ;;
        -*) echo "run_follower.sh: unknown option $1" >&2; exit 2 ;;
        *) if [ -z "$NAME" ]; then NAME="$1"; else CONFIG="$1"; fi ;;
    esac
    shift
done
[ -n "$NAME" ] || { echo "run_follower.sh: name the follower (e.g. robot2)" >&2; exit 2; }
[ -f "$CONFIG" ] || { echo "run_follower.sh: config $CONFIG not found" >&2; exit 2; }
"$ROOT/scripts/setup.sh" || exit 1
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
# shellcheck disable=SC1091
source "$ROOT/scripts/formation_lib.sh"
# the config read by the package's parser (a bad one: one line, exit 2), and NAME one of its
# followers before anything starts (a name with a space made rcl's start-up a traceback)
fc_read_config run_follower.sh "$CONFIG"
case ",$FOLLOWERS," in
    *",$NAME,"*) ;;
    *) echo "run_follower.sh: '$NAME' is not a follower of $CONFIG" \
            "(formation.followers: ${FOLLOWERS:-none})" >&2; exit 2 ;;
esac
# run_formation.sh takes a domain of its own when ROS_DOMAIN_ID is unset: join it explicitly
[ -n "${ROS_DOMAIN_ID:-}" ] || echo "run_follower.sh: ROS_DOMAIN_ID is not set: joining" \
    "domain 0; a formation started by run_formation.sh names its domain in its first lines" >&2
ARGS=(--ros-args --params-file "$CONFIG" -p "time_mode:=$MODE" -r "__ns:=/$NAME")
declare -a PIDS=()
for exe in $WHICH; do
    ros2 run formation_control "$exe" "${ARGS[@]}" "${EXTRA[@]}" &
    PIDS+=("$!")
done
STOPPING=0
trap 'STOPPING=1; kill -TERM "${PIDS[@]}" 2>/dev/null' INT TERM
STATUS=0
declare -a LEFT=("${PIDS[@]}")
# the first node to end: a failure (a refused parameter, a crash) stops the other, so that a
# robot is not left running without its controller (or a controller without its robot)
while [ "${#LEFT[@]}" -gt 0 ]; do
    wait -n "${LEFT[@]}"; code=$?
    declare -a RUNNING=()
    for pid in "${LEFT[@]}"; do kill -0 "$pid" 2>/dev/null && RUNNING+=("$pid"); done
    if [ "${#RUNNING[@]}" = "${#LEFT[@]}" ]; then continue; fi   # the trap woke the wait
    LEFT=("${RUNNING[@]}")
    [ "$code" = 0 ] || [ "$code" = 130 ] || [ "$code" = 143 ] || STATUS=1
    if [ "$STATUS" = 1 ] && [ "$STOPPING" = 0 ] && [ "${#LEFT[@]}" -gt 0 ]; then
        echo "run_follower.sh: a node of $NAME ended with exit $code: stopping the other" >&2
        STOPPING=1
        kill -TERM "${LEFT[@]}" 2>/dev/null
    fi
done
exit $STATUS
