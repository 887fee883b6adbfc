# Shared by run_formation.sh and netns_formation.sh; source it after scripts/env.sh.

# fc_read_config PROG CONFIG: sets FOLLOWERS ("robot1,robot2,..." or "") and CONFIG_DURATION [s]
# through the package's own config parser; a bad config ends the script with one line, exit 2.
fc_read_config() {
    read -r FOLLOWERS CONFIG_DURATION < <(python - "$1" "$2" <<'PY'
import sys
from formation_control.core.config import load_scenario
from formation_control.core.errors import ParameterError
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
