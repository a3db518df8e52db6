# Source me: the built workspace's environment (.venv + install/setup.bash). Used by ./ccc and make.
_ccc_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export VIRTUAL_ENV="$_ccc_root/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
_ccc_u=$(set +o | grep nounset); set +u
. "$_ccc_root/install/setup.bash"
eval "$_ccc_u"; unset _ccc_u _ccc_root
