#!/usr/bin/env bash
# Hosts apart: the formation across network namespaces joined by veth, with random packet loss.
#
#   scripts/netns_formation.sh [CONFIG] [--hosts N] [--loss P] [--duration S] [--out DIR]
#                              [--baseline] [--settle S] [--no-plots] [--keep-namespaces]
#
# Needs root and iproute2; --loss > 0 also needs iptables (Debian package `iptables`).
# Makes the namespaces fc<pid>-sw (a bridge, the "switch"), fc<pid>-gs (the ground station: virtual
# leader, checker, recorder) and fc<pid>-h1 .. -hN (robot computers: the followers dealt round
# robin, each host's robot_sims and follower_controllers in one `formation` process), joined by
# veth to the bridge on 10.213.0.0/24. Every address exists only inside those namespaces, which
# are deleted on exit (also on Ctrl-C). DDS runs over UDPv4 only (no shared memory), with
# discovery over multicast on the subnet, so every message crosses a veth. --loss P drops each
# incoming packet with probability P inside every namespace (iptables -m statistic --mode random).
#
# Runs realtime for the duration (default 30 s), writes DIR/<run>/{bag,checker_summary.json,
# report,logs}. With --baseline (the default when --loss > 0) it first runs the same formation
# lossless and then compares the two bags with `analyze --baseline` (|D_loss - D_lossless| after
# settling against 2 b_D; --no-plots: the reports without their figures). Exit codes: 0 ok,
# 1 a run or the comparison failed, 2 bad usage, 77 cannot run here (not root, no `ip netns`,
# no iptables); the reason is printed.
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
CONFIG="$ROOT/config/example2_pentagon.yaml"
HOSTS=2
LOSS=0.1
DURATION=30
OUT=""
BASELINE=auto
SETTLE=""
PLOTS=1
KEEP=0
usage() { sed -n '2,21p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }
while [ $# -gt 0 ]; do
    case "$1" in
        --hosts) HOSTS="${2:?--hosts needs a number}"; shift ;;
        --loss) LOSS="${2:?--loss needs a probability}"; shift ;;
        --duration) DURATION="${2:?--duration needs seconds}"; shift ;;
        --out) OUT="${2:?--out needs a directory}"; shift ;;
        --baseline) BASELINE=1 ;;
        --no-baseline) BASELINE=0 ;;
        --settle) SETTLE="${2:?--settle needs seconds}"; shift ;;
        --no-plots) PLOTS=0 ;;
        --keep-namespaces) KEEP=1 ;;
        -h|--help) usage; exit 0 ;;
        -*) echo "netns_formation.sh: unknown option $1" >&2; usage >&2; exit 2 ;;
        *) CONFIG="$1" ;;
    esac
    shift
done
skip() { echo "netns_formation.sh: cannot run here: $*" >&2; exit 77; }
[[ "$HOSTS" =~ ^[1-9][0-9]?$ ]] || { echo "netns_formation.sh: --hosts $HOSTS: 1..99" >&2; exit 2; }
[[ "$DURATION" =~ ^[0-9]+$ ]] && [ "$DURATION" -gt 0 ] ||
    { echo "netns_formation.sh: --duration $DURATION: whole seconds > 0" >&2; exit 2; }
[ -f "$CONFIG" ] || { echo "netns_formation.sh: config $CONFIG not found" >&2; exit 2; }
CONFIG="$(cd "$(dirname "$CONFIG")" && pwd)/$(basename "$CONFIG")"
[ "$(id -u)" = 0 ] || skip "network namespaces need root (run as root or under sudo)"
command -v ip >/dev/null || skip "iproute2's ip is not installed (Debian package iproute2)"
"$ROOT/scripts/setup.sh" || exit 1
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
FC_PY=(python -m formation_control.runs)
LOSSY=$("${FC_PY[@]}" probability "$LOSS") ||
    { echo "netns_formation.sh: --loss $LOSS: a probability in [0, 1)" >&2; exit 2; }
if [ "$LOSSY" = 1 ]; then
    command -v iptables >/dev/null ||
        skip "--loss needs iptables (Debian package iptables: apt-get install iptables)"
fi
[ "$BASELINE" = auto ] && BASELINE=$LOSSY

# shellcheck disable=SC1091
source "$ROOT/scripts/formation_lib.sh"
fc_read_config netns_formation.sh "$CONFIG"
[ -n "$FOLLOWERS" ] || { echo "netns_formation.sh: the config has no followers" >&2; exit 2; }
fc_deal_followers "$HOSTS"
HOSTS=${#HOSTED[@]}          # no more hosts than followers
OUT="${OUT:-$ROOT/runs/$(date +%Y%m%d-%H%M%S)-netns-$(basename "$CONFIG" .yaml)}"
mkdir -p "$OUT" || exit 1
OUT="$(cd "$OUT" && pwd)"

ID="fc$$"
SW="$ID-sw"
GS="$ID-gs"
NAMESPACES=("$GS")
for ((h = 1; h <= HOSTS; h++)); do NAMESPACES+=("$ID-h$h"); done
declare -a PIDS=() NAMES=()
cleanup() {
    local pid
    for pid in "${PIDS[@]}"; do kill -TERM "$pid" 2>/dev/null; done
    sleep 0.5
    for pid in "${PIDS[@]}"; do kill -KILL "$pid" 2>/dev/null; done
    if [ "$KEEP" = 0 ]; then
        for ns in "${NAMESPACES[@]}" "$SW"; do
            # a namespace's processes must be gone before its veth ends are freed
            ip netns pids "$ns" 2>/dev/null | xargs -r kill -KILL 2>/dev/null
            ip netns del "$ns" 2>/dev/null
        done
    fi
}
INTERRUPTED=0
trap 'cleanup' EXIT
trap 'INTERRUPTED=1' INT TERM

echo "netns_formation: $(basename "$CONFIG"), ${DURATION} s realtime, loss $LOSS, hosts:" \
     "$GS (leader, checker, recorder)$(for ((h = 1; h <= HOSTS; h++)); do
         printf ', %s (%s)' "$ID-h$h" "${HOSTED[h-1]}"; done)"
echo "netns_formation: output in $OUT"
net() { "$@" || { echo "netns_formation.sh: failed: $*" >&2; exit 1; }; }
net ip netns add "$SW"
net ip -n "$SW" link set lo up
net ip -n "$SW" link add br0 type bridge mcast_snooping 0
net ip -n "$SW" link set br0 up
k=0
for ns in "${NAMESPACES[@]}"; do
    k=$((k + 1))
    net ip netns add "$ns"
    # created straight inside the namespaces: nothing appears in the caller's namespace
    net ip -n "$SW" link add "port$k" type veth peer name eth0 netns "$ns"
    net ip -n "$SW" link set "port$k" master br0 up
    net ip -n "$ns" link set lo up
    net ip -n "$ns" addr add "10.213.0.$k/24" dev eth0
    net ip -n "$ns" link set eth0 up
    net ip -n "$ns" route add 224.0.0.0/4 dev eth0   # DDS discovery multicast
done

# DDS across the namespaces: UDPv4 only (shared memory would bypass the veth and the loss),
# discovery on the subnet, not localhost only.
NETNS_ENV=(env -u ROS_LOCALHOST_ONLY ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET
           FASTDDS_BUILTIN_TRANSPORTS=UDPv4 "ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-0}")
in_ns() {   # in_ns NS LOG CMD...: start CMD in NS in the background
    local ns="$1" log="$2"; shift 2
    ip netns exec "$ns" "${NETNS_ENV[@]}" "$@" >"$log" 2>&1 &
    PIDS+=("$!"); NAMES+=("$(basename "$log" .log)")
}
set_loss() {   # set_loss P: drop incoming packets with probability P in every host namespace
    local ns
    for ns in "${NAMESPACES[@]}"; do
        ip netns exec "$ns" iptables -F INPUT 2>/dev/null
        if "${FC_PY[@]}" positive "$1"; then
            net ip netns exec "$ns" iptables -A INPUT -i eth0 -m statistic --mode random \
                --probability "$1" -j DROP
        fi
    done
}
rx_packets() { ip -n "$1" -s link show eth0 | awk '/RX:/ {getline; print $2; exit}'; }
declare -A RX0=()
count_from_now() { local ns; for ns in "${NAMESPACES[@]}"; do RX0[$ns]=$(rx_packets "$ns"); done; }
dropped() {   # packets the loss rule dropped of those that arrived since count_from_now
    local ns drop rx
    for ns in "${NAMESPACES[@]}"; do
        drop=$(ip netns exec "$ns" iptables -L INPUT -v -n -x 2>/dev/null |
            awk '/DROP/ {print $1; exit}')
        rx=$(( $(rx_packets "$ns") - ${RX0[$ns]:-0} ))
        "${FC_PY[@]}" dropped "$ns" "$drop" "$rx"
    done
}

run_once() {   # run_once NAME LOSS -> DIR/NAME
    local name="$1" loss="$2" dir="$OUT/$1" h i code status=0
    mkdir -p "$dir/logs"
    PIDS=(); NAMES=()
    set_loss "$loss"
    count_from_now
    COMMON=(--params-file "$CONFIG" -p time_mode:=realtime)
    for ((h = 1; h <= HOSTS; h++)); do
        in_ns "$ID-h$h" "$dir/logs/host$h.log" ros2 run formation_control formation \
            --ros-args "${COMMON[@]}" -p host_leader:=false -p host_checker:=false \
            -p "host_followers:=${HOSTED[h-1]}"
    done
    # with loss, t = 0 waits 7 s after the leader sees every follower, not 2: what the leader
    # cannot see is whether each robot host has matched its pose publisher, and a lost
    # discovery message is repaired on the next heartbeat (3 s). With 2 s, one robot host in
    # a run went its first 2.5 s without a leader pose, and its robots stood
    local lossy=0 start_delay=2.0
    "${FC_PY[@]}" positive "$loss" && lossy=1 && start_delay=7.0
    in_ns "$GS" "$dir/logs/ground_station.log" ros2 run formation_control formation \
        --ros-args "${COMMON[@]}" -p "start_delay:=$start_delay" \
        -p host_followers:=none -p "output:=$dir/bag" \
        -p "summary_path:=$dir/checker_summary.json" -p "run_duration:=$DURATION" \
        -p wait_for_graph:=true -p "wait_for_nodes:=[checker, recorder]" \
        -p "ready_file:=$dir/logs/leader_started.json"
    echo "netns_formation: [$name] loss $loss: waiting for discovery across the namespaces"
    local ready_by=$((SECONDS + ${START_TIMEOUT:-120}))
    until [ -f "$dir/logs/leader_started.json" ]; do   # the leader writes it at t = 0
        for i in "${!PIDS[@]}"; do
            kill -0 "${PIDS[$i]}" 2>/dev/null && continue
            echo "netns_formation: [$name] ${NAMES[$i]} died; see $dir/logs/${NAMES[$i]}.log" >&2
            tail -n 5 "$dir/logs/${NAMES[$i]}.log" >&2
            return 1
        done
        if [ $SECONDS -ge $ready_by ] || [ $INTERRUPTED = 1 ]; then
            [ $INTERRUPTED = 1 ] || { echo "netns_formation: [$name] the graph did not" \
                "connect across the namespaces:" >&2
                grep 'waiting before' "$dir/logs/ground_station.log" | tail -n 1 >&2; }
            return 1
        fi
        sleep 0.2
    done
    echo "netns_formation: [$name] t = 0, running ${DURATION} s"
    local end=$((SECONDS + DURATION))
    while [ $SECONDS -lt $end ] && [ $INTERRUPTED = 0 ]; do
        for i in "${!PIDS[@]}"; do
            kill -0 "${PIDS[$i]}" 2>/dev/null && continue
            echo "netns_formation: [$name] ${NAMES[$i]} died; see $dir/logs/${NAMES[$i]}.log" >&2
            status=1
        done
        [ $status = 0 ] || break
        sleep 0.2
    done
    [ $lossy = 1 ] &&
        dropped | sed "s/^/netns_formation: [$name] /"
    # robots first, then the ground station (the checker and the recorder see the last message)
    for ((i = 0; i < ${#PIDS[@]} - 1; i++)); do kill -TERM "${PIDS[$i]}" 2>/dev/null; done
    sleep 1
    kill -TERM "${PIDS[-1]}" 2>/dev/null
    for i in "${!PIDS[@]}"; do
        local deadline=$((SECONDS + 15))
        while kill -0 "${PIDS[$i]}" 2>/dev/null && [ $SECONDS -lt $deadline ]; do sleep 0.1; done
        if kill -0 "${PIDS[$i]}" 2>/dev/null; then
            echo "netns_formation: [$name] ${NAMES[$i]} did not stop, killing it" >&2
            kill -KILL "${PIDS[$i]}" 2>/dev/null; status=1
        fi
        wait "${PIDS[$i]}"; code=$?
        if [ "$code" = 14 ]; then    # the node's teardown alarm, after saving everything
            echo "netns_formation: [$name] warning: ${NAMES[$i]} hung in rclpy's teardown" \
                 "and ended by its 5 s alarm (exit 14)" >&2
        elif [ "$code" != 0 ] && [ "$code" != 130 ] && [ "$code" != 143 ]; then
            echo "netns_formation: [$name] ${NAMES[$i]} exited with status $code" >&2; status=1
        fi
    done
    PIDS=(); NAMES=()
    [ $INTERRUPTED = 1 ] && return 130
    return $status
}

STATUS=0
RUNS=()
if [ "$BASELINE" = 1 ]; then
    run_once lossless 0 || STATUS=$?
    RUNS+=(lossless)
fi
if [ $STATUS = 0 ] && { [ "$LOSSY" = 1 ] || [ "$BASELINE" = 0 ]; }; then
    run_once "loss$LOSS" "$LOSS" || STATUS=$?
    RUNS+=("loss$LOSS")
fi
[ $STATUS = 130 ] && { echo "netns_formation: interrupted"; exit 130; }
for run in "${RUNS[@]}"; do
    [ -d "$OUT/$run/bag" ] || { echo "netns_formation: [$run] no bag written" >&2; STATUS=1; continue; }
    ARGS=("$OUT/$run/bag" --config "$CONFIG" --out "$OUT/$run/report")
    [ "$PLOTS" = 1 ] || ARGS+=(--no-plots)
    if [ "$run" != lossless ] && [ "$BASELINE" = 1 ]; then
        ARGS+=(--baseline "$OUT/lossless/bag")
        [ -n "$SETTLE" ] && ARGS+=(--settle "$SETTLE")
    fi
    analyze "${ARGS[@]}" | sed "s/^/netns_formation: [$run] /"
    code=${PIPESTATUS[0]}
    [ "$code" = 0 ] || { echo "netns_formation: [$run] analyze exited $code" >&2; STATUS=1; }
    "${FC_PY[@]}" netns-verdict "$OUT/$run/checker_summary.json" \
        "$OUT/$run/report/summary.json" "$FOLLOWERS" "$run" || STATUS=1
done
echo "netns_formation: $([ $STATUS = 0 ] && echo ok || echo FAILED); output in $OUT"
exit $STATUS
