# Shared by run_formation.sh and netns_formation.sh; source it after scripts/env.sh.

# fc_read_config PROG CONFIG: sets FOLLOWERS ("robot1,robot2,..." or "") and CONFIG_DURATION [s]
# through the package's own config parser; a bad config ends the script with one line, exit 2.
fc_read_config() {
    read -r FOLLOWERS CONFIG_DURATION < <(python - "$1" "$2" <<'PY'
import sys
from formation_control.core.config.parser import load_scenario
from formation_control.core.config.errors import ParameterError
try:
    sc = load_scenario(sys.argv[2])
except ParameterError as exc:
    print(f'{sys.argv[1]}: invalid config: {exc}', file=sys.stderr)
    sys.exit(2)
print(','.join(sc.follower_names) or '-', sc.duration)
PY
    ) || exit 2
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

# fc_positive_seconds PROG OPTION VALUE: VALUE must be a finite number > 0 (it is only ever
# passed as data: an argument, never pasted into code); else one line and exit 2.
fc_positive_seconds() {
    python3 - "$3" <<'PY' 2>/dev/null ||
import math, sys
try:
    value = float(sys.argv[1])
except ValueError:
    sys.exit(1)
sys.exit(0 if math.isfinite(value) and value > 0 else 1)
PY
    { echo "$1: $2 '$3': must be a number of seconds > 0" >&2; exit 2; }
}

# fc_ceil VALUE: the smallest whole number >= VALUE (a checked positive number).
fc_ceil() { python3 -c 'import math, sys; print(math.ceil(float(sys.argv[1])))' "$1"; }

# fc_yaml_str VALUE: VALUE as a single-quoted YAML string, for -p NAME:=VALUE (rcl reads the
# value as YAML: an unquoted path is cut at " #" and may turn into a number or a bool).
fc_yaml_str() { local q="'"; printf "'%s'" "${1//$q/$q$q}"; }

# fc_isolate PROG: a ROS domain of the run's own. With ROS_DOMAIN_ID unset, takes the first
# domain that no other formation_control run holds (a lock in $FC_LOCK_DIR) and on which no
# node at all answers; with ROS_DOMAIN_ID set, uses it, but refuses (exit 2, one line) when
# another run holds it or a formation's nodes are on it. Single-host layouts also keep
# discovery on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless set). The lock is
# held until the script (and the nodes it started) exit.
FC_LOCK_DIR="${FC_LOCK_DIR:-/tmp/formation_control-domains}"
fc_isolate() {
    local prog="$1" d found
    mkdir -p "$FC_LOCK_DIR" 2>/dev/null && chmod 1777 "$FC_LOCK_DIR" 2>/dev/null
    if [ -n "${ROS_DOMAIN_ID:-}" ]; then
        [[ "$ROS_DOMAIN_ID" =~ ^[0-9]+$ ]] && [ "$ROS_DOMAIN_ID" -le 232 ] ||
            { echo "$prog: ROS_DOMAIN_ID '$ROS_DOMAIN_ID': must be a number in 0..232" >&2; exit 2; }
        exec {FC_LOCK_FD}>"$FC_LOCK_DIR/$ROS_DOMAIN_ID.lock"
        if ! flock -n "$FC_LOCK_FD"; then
            echo "$prog: another formation_control run is using ROS_DOMAIN_ID=$ROS_DOMAIN_ID;" \
                 "unset ROS_DOMAIN_ID to take a free domain" >&2; exit 2
        fi
        if found=$(python -m formation_control.cli.domain_probe "$ROS_DOMAIN_ID" \
                --seconds 4); then :; else
            [ $? = 3 ] || { echo "$prog: cannot look at ROS_DOMAIN_ID=$ROS_DOMAIN_ID" >&2; exit 1; }
            echo "$prog: another formation is running on ROS_DOMAIN_ID=$ROS_DOMAIN_ID" \
                 "($found); unset ROS_DOMAIN_ID to take a free domain" >&2; exit 2
        fi
    else
        for d in $(seq 215 232) $(seq 1 214); do
            exec {FC_LOCK_FD}>"$FC_LOCK_DIR/$d.lock"
            if flock -n "$FC_LOCK_FD"; then
                if python -m formation_control.cli.domain_probe "$d" --any >/dev/null; then
                    export ROS_DOMAIN_ID="$d"; break
                fi
            fi
            exec {FC_LOCK_FD}>&-
        done
        [ -n "${ROS_DOMAIN_ID:-}" ] ||
            { echo "$prog: no free ROS domain (every one of 1..232 is in use)" >&2; exit 1; }
    fi
    return 0
}
