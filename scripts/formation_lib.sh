# Shared by run_formation.sh and netns_formation.sh; source it after scripts/env.sh. What is not
# starting and stopping processes is Python: python -m formation_control.runs COMMAND.

# fc_read_config PROG CONFIG: sets FOLLOWERS ("robot1,robot2,..." or "") and CONFIG_DURATION [s]
# through the package's own config parser; a bad config ends the script with one line, exit 2.
fc_read_config() {
    local line
    line=$(python -m formation_control.runs config "$1" "$2") || exit 2
    read -r FOLLOWERS CONFIG_DURATION <<<"$line"
    [ "$FOLLOWERS" = "-" ] && FOLLOWERS=""
    return 0
}

# fc_deal_followers N: HOSTED[0..N-1] = the followers of $FOLLOWERS dealt round robin to N
# processes or hosts, each a comma list (fewer entries when there are fewer followers).
fc_deal_followers() {
    local i list
    IFS=',' read -r -a list <<<"$FOLLOWERS"
    HOSTED=()
    for i in "${!list[@]}"; do
        HOSTED[i % $1]="${HOSTED[i % $1]:+${HOSTED[i % $1]},}${list[$i]}"
    done
}

# fc_isolate PROG: a ROS domain of the run's own (exported as ROS_DOMAIN_ID), held by a lease
# process until this script exits: the first free domain, or the given ROS_DOMAIN_ID unless
# another run or a formation is on it (then one line, exit 2). See formation_control/runs/
# domain_lease.py.
fc_isolate() {
    local lease=""
    exec {FC_LEASE_FD}< <(python -m formation_control.runs lease "$1" "$$")
    FC_LEASE_PID=$!
    read -r -u "$FC_LEASE_FD" lease
    case "$lease" in
        domain=*) export ROS_DOMAIN_ID="${lease#domain=}" ;;
        exit=*) exit "${lease#exit=}" ;;
        *) echo "$1: could not take a ROS domain (the lease process ended)" >&2; exit 1 ;;
    esac
    trap 'kill "$FC_LEASE_PID" 2>/dev/null' EXIT
}
