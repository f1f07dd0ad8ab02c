# Environment for running the ROS 2 wheels from the venv: source it from bash in the repository
# (the Makefile does). get_package_share_directory needs the venv prefix on AMENT_PREFIX_PATH.
_here=$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)
export AMENT_PREFIX_PATH="$_here/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
unset _here
