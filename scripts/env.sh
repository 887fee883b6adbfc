# Source me:  source scripts/env.sh
# Activates .venv and install/setup.bash; where no real `ros2` is on PATH, puts the small
# `ros2 run` / `ros2 pkg executables` fallback first on PATH. Run scripts/setup.sh first (the
# scripts that need it do so themselves).
_fc_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ ! -f "$_fc_root/.venv/bin/activate" ] || [ ! -f "$_fc_root/install/setup.bash" ]; then
    echo "env.sh: not set up yet; run $_fc_root/scripts/setup.sh first" >&2
    return 1 2>/dev/null || exit 1
fi
# shellcheck disable=SC1091
source "$_fc_root/.venv/bin/activate"
# install/setup.bash expects unset variables to be tolerated: nounset off while it runs, then
# back as the caller had it (a script under set -u keeps it)
case "$-" in *u*) _fc_nounset=1 ;; *) _fc_nounset= ;; esac
set +u
# shellcheck disable=SC1091
source "$_fc_root/install/setup.bash"
[ -n "$_fc_nounset" ] && set -u
_fc_ros2="$(command -v ros2 2>/dev/null || true)"
if [ -z "$_fc_ros2" ] || [ "$_fc_ros2" = "$_fc_root/scripts/ros2_fallback/ros2" ]; then
    case ":$PATH:" in
        *":$_fc_root/scripts/ros2_fallback:"*) ;;
        *) export PATH="$_fc_root/scripts/ros2_fallback:$PATH" ;;
    esac
fi
case ":$PATH:" in
    *":$_fc_root/scripts/bin:"*) ;;
    *) export PATH="$_fc_root/scripts/bin:$PATH" ;;   # simulate, check_formation, analyze
esac
export FORMATION_CONTROL_ROOT="$_fc_root"
# NUMBA's on-disk cache of the offline simulator kernel lives inside the repository.
export NUMBA_CACHE_DIR="${NUMBA_CACHE_DIR:-$_fc_root/build/numba-cache}"
unset _fc_root _fc_ros2 _fc_nounset
