#!/usr/bin/env bash
# One follower by name: its robot_sim and follower_controller, in namespace /NAME, in the
# foreground (e.g. to restart one robot of a running formation, or to run it on another host).
#
#   scripts/run_follower.sh NAME [CONFIG] [--lockstep] [--sim-only | --controller-only]
#                           [-- ROS_ARGS...]
#
# CONFIG defaults to config/example2_pentagon.yaml. Extra ROS arguments after `--` go to both
# nodes (e.g. -- -p leader_timeout:=1.0). Ctrl-C stops both; the exit status is non-zero if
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
        -h|--help) sed -n '2,10p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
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
# run_formation.sh takes a domain of its own when ROS_DOMAIN_ID is unset: join it explicitly
[ -n "${ROS_DOMAIN_ID:-}" ] || echo "run_follower.sh: ROS_DOMAIN_ID is not set: joining" \
    "domain 0; a formation started by run_formation.sh names its domain in its first lines" >&2
ARGS=(--ros-args --params-file "$CONFIG" -p "time_mode:=$MODE" -r "__ns:=/$NAME")
declare -a PIDS=()
for exe in $WHICH; do
    ros2 run formation_control "$exe" "${ARGS[@]}" "${EXTRA[@]}" &
    PIDS+=("$!")
done
trap 'kill -TERM "${PIDS[@]}" 2>/dev/null' INT TERM
STATUS=0
for pid in "${PIDS[@]}"; do
    wait "$pid"; code=$?
    # wait returns early (>128) when the trap fires: wait again for the real exit
    while kill -0 "$pid" 2>/dev/null; do wait "$pid"; code=$?; done
    [ "$code" = 0 ] || [ "$code" = 130 ] || STATUS=1
done
exit $STATUS
